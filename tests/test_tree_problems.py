"""The tree-file loader's refusals: every problem of a malformed file names file.xml:LINE,
with a did-you-mean where a name is close. Helpers: tests/tree_support.py."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
from py_trees.common import Status
from tree_support import (  # noqa: F401 - _fresh_state is the autouse fixture
    MAIN_WITH_STAGES,
    PALETTE,
    STAGE,
    Busy,
    DescendUntilContact,
    FailTimes,
    FakeClock,
    IsReady,
    ReadText,
    ReadValue,
    WriteValue,
    _fresh_state,
    assert_problem,
    assert_warning,
    bb,
    error_of,
    line_of,
    load,
    stages_file,
    tick,
    tree_file,
    write,
)


# --- malformed files: every problem names file.xml:LINE ----------------------------------------
def test_unknown_node_with_suggestion(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContct speed="0.1"/>')
    error = error_of(path)
    assert_problem(error, path, line_of(path, "DescendUntilContct"),
                   "unknown node 'DescendUntilContct' (did you mean 'DescendUntilContact'?)")
    assert (error.file, error.line) == (str(path), line_of(path, "DescendUntilContct"))


def test_unknown_port_with_suggestion(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="d" sped="0.1"/>')
    assert_problem(error_of(path), path, line_of(path, "sped"),
                   "node 'd' (DescendUntilContact) has no port 'sped' (did you mean 'speed'?)")


def test_bad_literal_type(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="d" speed="fast"/>')
    assert_problem(error_of(path), path, line_of(path, "fast"),
                   "node 'd' (DescendUntilContact): port 'speed' (float): 'fast' is not a number")


def test_literal_outside_the_port_choices(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="d" speed="1" method="magic"/>')
    assert_problem(error_of(path), path, line_of(path, "magic"),
                   "port 'method' (str): 'magic' is not one of oracle, pca")


def test_missing_required_port(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="d"/>')
    assert_problem(error_of(path), path, line_of(path, "DescendUntilContact"),
                   "missing required port 'speed' (float)")


def test_decorator_with_two_children(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Timeout name="limit" msec="10">
          <IsReady/>
          <IsReady/>
        </Timeout>
    """)
    assert_problem(error_of(path), path, line_of(path, "<Timeout"),
                   "decorator node 'limit' (Timeout) takes exactly one child, found 2")


def test_leaf_with_a_child_and_empty_composite(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <IsReady name="r"><IsReady/></IsReady>
          <Fallback name="empty"/>
        </Sequence>
    """)
    error = error_of(path)
    assert_problem(error, path, line_of(path, 'name="r"'), "is a leaf and takes no children")
    assert_problem(error, path, line_of(path, "empty"), "needs at least one child")


def test_unknown_subtree_id_with_suggestion(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Stge" name="s"/></BehaviorTree>
        {STAGE}
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, "Stge"),
                   "unknown SubTree ID 'Stge' (did you mean 'Stage'?)")


def test_recursive_subtree(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="A"/></BehaviorTree>
          <BehaviorTree ID="A"><SubTree ID="B"/></BehaviorTree>
          <BehaviorTree ID="B">
            <Sequence>
              <SubTree ID="A"/>
            </Sequence>
          </BehaviorTree>
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, '<SubTree ID="A"/>', 2),
                   "recursive SubTree 'A': Main -> A -> B -> A")


def test_duplicate_tree_id_names_both_lines(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><IsReady/></BehaviorTree>
          <BehaviorTree ID="Main"><IsReady/></BehaviorTree>
        </root>
    """)
    first, second = line_of(path, "BehaviorTree ID", 1), line_of(path, "BehaviorTree ID", 2)
    assert_problem(error_of(path), path, second,
                   f"duplicate BehaviorTree ID 'Main' (also defined at {path}:{first})")


def test_xml_syntax_error(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <IsReady>
        </Sequence>
    """)
    assert_problem(error_of(path), path, line_of(path, "</Sequence>"), "XML syntax error",
                   "mismatch")


@pytest.mark.parametrize("declaration", [
    '<!DOCTYPE root [<!ENTITY x "boom">]>',
    '<!DOCTYPE root SYSTEM "file:///etc/passwd">',
])
def test_doctype_and_entities_are_refused(tmp_path: Path, declaration: str) -> None:
    path = write(tmp_path, "file.xml", f"""
        <?xml version="1.0"?>
        {declaration}
        <root BTCPP_format="4"><BehaviorTree ID="Main"><IsReady name="&x;"/></BehaviorTree></root>
    """)
    assert_problem(error_of(path), path, 2, "<!DOCTYPE> is refused", "entity expansion")


def test_a_bad_pre_condition_is_reported_with_line_and_column(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<IsReady name="r" _skipIf="done == == true"/>')
    assert_problem(error_of(path), path, line_of(path, "_skipIf"),
                   "node 'r' (IsReady) _skipIf: script error at column 9: expected a value, "
                   "found '=='")


def test_a_bad_script_is_reported_with_line_and_column(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <Script code="x := os.system(1)"/>
        </Sequence>
    """)
    assert_problem(error_of(path), path, line_of(path, "<Script"), "port 'code': script error "
                   "at column 8: 'os.': attribute access is not part of the script language")


def test_a_switch_needs_its_default_child(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<Switch2 variable="{v}" case_1="a"><IsReady/><IsReady/>'
                               '</Switch2>')
    assert_problem(error_of(path), path, line_of(path, "Switch2"),
                   "Switch2 takes exactly 3 children, found 2")


def test_unknown_set_port_with_suggestion(tmp_path: Path) -> None:
    path = stages_file(tmp_path)
    assert_problem(error_of(path, overrides={"vbb": "1"}), path,
                   line_of(path, '<SubTree ID="Main">'),
                   "--set vbb=1: main tree 'Main' has no port 'vbb' (did you mean 'vb'?)")


def test_bad_set_value(tmp_path: Path) -> None:
    path = stages_file(tmp_path)
    assert_problem(error_of(path, overrides={"vb": "high"}), path,
                   line_of(path, 'name="vb"'),
                   "--set vb=high: port 'vb' (float): 'high' is not a number")


def test_unknown_node_override_with_suggestion(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="descend" speed="1"/>')
    error = error_of(path, node_overrides={"descnd": {"speed": "2"}})
    assert_problem(error, path, line_of(path, "BehaviorTree"),
                   "--set descnd.speed: no node named 'descnd' (did you mean 'descend'?)")


def test_bad_node_override_value(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<DescendUntilContact name="descend" speed="1"/>')
    error = error_of(path, node_overrides={"descend": {"speed": "slow"}})
    assert_problem(error, path, line_of(path, "descend"),
                   "--set descend.speed=slow: port 'speed' (float): 'slow' is not a number")


def test_subtree_literal_checked_against_the_declared_type(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <SubTree ID="Stage" name="s" v="lots"/>
          </BehaviorTree>
        {STAGE}
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, "lots"),
                   "SubTree 's' (Stage): port 'v' (float): 'lots' is not a number")


def test_subtree_unknown_port_with_suggestion(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <SubTree ID="Stage" name="s" reslt="{{r}}"/>
          </BehaviorTree>
        {STAGE}
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, "reslt"),
                   "has no port 'reslt' (did you mean 'result'?)")


def test_untyped_subtree_literal_is_checked_at_the_inner_port(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Inner" name="in" speed="quick"/></BehaviorTree>
          <BehaviorTree ID="Inner">
            <DescendUntilContact name="d" speed="{speed}"/>
          </BehaviorTree>
        </root>
    """)
    error = error_of(path)
    assert_problem(error, path, line_of(path, 'speed="{speed}"'),
                   "port 'speed' (float) gets {speed} = 'quick'", "'quick' is not a number")


def test_output_bound_to_a_literal_is_refused(tmp_path: Path) -> None:
    path = tree_file(tmp_path, '<WriteValue name="w" value="1" out="not a key"/>')
    assert_problem(error_of(path), path, line_of(path, "not a key"),
                   "output port 'out' needs a blackboard key")


def test_key_type_disagreement(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <WriteValue name="w" value="1" out="{x}"/>
          <ReadText name="r" text="{x}"/>
        </Sequence>
    """)
    assert_problem(error_of(path), path, line_of(path, 'text="{x}"'),
                   "'s/r' port 'text' (str) reads /x, which 's/w' port 'out'", "writes as float")


def test_recursive_include(tmp_path: Path) -> None:
    write(tmp_path, "other.xml", '<root BTCPP_format="4">\n<include path="file.xml"/>\n</root>')
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <include path="other.xml"/>
          <BehaviorTree ID="Main"><IsReady/></BehaviorTree>
        </root>
    """)
    error = error_of(path)
    assert "other.xml:2: recursive include: file.xml -> other.xml -> file.xml" in str(error)


def test_no_format_version_is_read_as_4_with_a_warning(tmp_path: Path) -> None:
    """BT.CPP 4.10 reads a <root> without BTCPP_format as version 4 and prints a warning."""
    path = write(tmp_path, "file.xml", '<root main_tree_to_execute="Main">\n'
                                       '<BehaviorTree ID="Main"><IsReady/></BehaviorTree>\n'
                                       '</root>\n')
    assert_warning(load(path), path, 1, 'read as BTCPP_format="4"')


def test_attribute_line_in_a_multi_line_element(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <DescendUntilContact
            name="d"
            speed="0.1"
            limit="many"/>
    """)
    assert_problem(error_of(path), path, line_of(path, "many"), "'many' is not an int")


def test_all_problems_of_a_file_in_one_error(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <DescendUntilContct speed="0.1"/>
          <DescendUntilContact name="d" speed="fast"/>
          <IsReady name="r" _while="x +"/>
        </Sequence>
    """)
    error = error_of(path)
    lines = str(error).splitlines()
    assert len(lines) == 3
    assert lines[0].startswith(f"{path}:{line_of(path, 'DescendUntilContct')}: unknown node")
    assert error.line == line_of(path, "DescendUntilContct")
    assert len(error.problems) == 3


def test_subtree_instances_need_distinct_names(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Sequence name="m">
              <Sequence name="x"><SubTree ID="Stage" name="s"/></Sequence>
              <Sequence name="y"><SubTree ID="Stage" name="s"/></Sequence>
            </Sequence>
          </BehaviorTree>
        {STAGE}
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, 'name="s"', 2),
                   "SubTree instance name 's' is used twice in one scope")




# --- a reactive parent with more than one asynchronous child: a tick would never end ----------
@pytest.mark.parametrize("body", [
    # BT.CPP's own refusal (src/xml_parsing.cpp): two AsyncSequence under a ReactiveSequence
    """<ReactiveSequence name="r">
         <AsyncSequence><IsReady/><IsReady/></AsyncSequence>
         <AsyncSequence><IsReady/><IsReady/></AsyncSequence>
       </ReactiveSequence>""",
    # the same loop through other wake-up nodes, deeper children and a ReactiveFallback
    """<ReactiveFallback name="r">
         <Inverter><AsyncFallback><IsReady/><IsReady/></AsyncFallback></Inverter>
         <Sequence><Repeat num_cycles="3"><IsReady/></Repeat></Sequence>
       </ReactiveFallback>""",
])
def test_a_reactive_parent_with_two_asynchronous_children_is_refused(tmp_path: Path,
                                                                     body: str) -> None:
    path = tree_file(tmp_path, body)
    error = error_of(path)
    assert_problem(error, path, line_of(path, 'name="r"'), "'r' has 2 asynchronous children",
                   "a tick never ends")
    assert len(error.problems) == 1


def test_a_reactive_parent_with_one_asynchronous_child_loads(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <ReactiveSequence name="r">
          <IsReady/>
          <AsyncSequence><IsReady/><IsReady/></AsyncSequence>
          <Busy/>
        </ReactiveSequence>""")
    assert load(path).root.name == "r"


# --- what BT.CPP accepts: loaded with a warning at file:line, meaning unchanged ----------------
def test_unescaped_ampersand_and_less_than_in_attributes_are_read_as_written(
        tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Sequence>
              <Script code="a:=1; b:= a<2 && a>0"/>
              <ScriptCondition code="b &amp;&amp; a &lt; 2"/>
              <ScriptCondition name="c" code="b && a<2"/>
            </Sequence>
          </BehaviorTree>
        </root>
    """)
    tree = load(path)
    script = line_of(path, "<Script ")
    assert_warning(tree, path, script, "unescaped '&' is read as '&'")
    assert_warning(tree, path, script, "unescaped '<' in an attribute value is read as '<'")
    assert_warning(tree, path, line_of(path, 'name="c"'), "unescaped '&'")
    assert len(tree.warnings) == 4  # one per line and kind; the escaped line has none
    assert tree.node("Sequence/c").binding("code").value.text == "b && a<2"
    assert tick(tree) is Status.SUCCESS


def test_text_before_root_and_inside_tree_elements_is_ignored(tmp_path: Path) -> None:
    body = """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            a note & more
            <IsReady/>
          </BehaviorTree>
        </root>
    """
    path = write(tmp_path, "file.xml", "exported by some tool\n" + textwrap.dedent(body))
    tree = load(path)
    assert_warning(tree, path, 1, "text before the <root> element is ignored")
    assert_warning(tree, path, line_of(path, "a note"), "unescaped '&'")
    assert_warning(tree, path, line_of(path, "<BehaviorTree"), "<BehaviorTree> contains text",
                   "ignored")
    assert tick(tree) is Status.SUCCESS


def test_text_after_root_stays_an_error(tmp_path: Path) -> None:
    """tinyxml2 (BT.CPP's parser) refuses text after the root element too."""
    path = write(tmp_path, "file.xml", '<root BTCPP_format="4"><BehaviorTree ID="Main">'
                                       "<IsReady/></BehaviorTree></root>\ntrailer\n")
    assert_problem(error_of(path), path, 2, "XML syntax error")


def test_strict_xml_errors_stay_errors(tmp_path: Path) -> None:
    """The repair does not hide a real syntax error: its line is still the file's own."""
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4">
          <BehaviorTree ID="Main">
            <Script code="a && b"/>
            <IsReady>
          </BehaviorTree>
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, "</BehaviorTree>"), "XML syntax error")


def test_a_subtree_attribute_its_tree_never_uses_is_a_warning(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Inner" name="in" speed="1" sped="2"/></BehaviorTree>
          <BehaviorTree ID="Inner"><DescendUntilContact speed="{speed}"/></BehaviorTree>
        </root>
    """)
    assert_warning(load(path), path, line_of(path, "sped"),
                   "its tree never uses {sped} (did you mean 'speed'?)", "has no effect")


def test_btcpp_model_type_names_and_unknown_types(tmp_path: Path) -> None:
    """Type names as BT.CPP's model export writes them (demangled, XML-escaped)."""
    vector = "std::vector&lt;double, std::allocator&lt;double&gt; &gt;"
    string = ("std::__cxx11::basic_string&lt;char, std::char_traits&lt;char&gt;, "
              "std::allocator&lt;char&gt; &gt;")
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><Sleep msec="1"/></BehaviorTree>
          <TreeNodesModel>
            <SubTree ID="Main">
              <input_port name="gains" type="{vector}" default="1;2"/>
              <input_port name="label" type="{string}" default="x"/>
              <input_port name="status" type="BT::NodeStatus" default="SUCCESS"/>
              <input_port name="pose" type="geometry_msgs::msg::PoseStamped" default="p"/>
            </SubTree>
            <Action ID="NotRegistered"/>
          </TreeNodesModel>
        </root>
    """)
    tree = load(path)
    assert tree.ports["gains"][1] == [1.0, 2.0]
    assert tree.ports["label"][0].type is str and tree.ports["status"][1] == "SUCCESS"
    assert tree.ports["pose"][0].type == "any"
    assert_warning(tree, path, line_of(path, "PoseStamped"), "the port is untyped")
    assert_warning(tree, path, line_of(path, "NotRegistered"),
                   "model of unknown node 'NotRegistered' is ignored")
    assert len(tree.warnings) == 2


def test_twin_sibling_names_and_slashes_in_names_are_warnings(tmp_path: Path) -> None:
    path = tree_file(tmp_path, """
        <Sequence name="s">
          <IsReady name="x"/>
          <IsReady name="x"/>
          <IsReady name="a/b"/>
        </Sequence>
    """)
    tree = load(path)
    assert_warning(tree, path, line_of(path, 'name="x"', 2), "two siblings are named 'x'")
    assert_warning(tree, path, line_of(path, "a/b"), "contains '/'")
    assert [child.name for child in tree.root.children] == ["x", "x", "a/b"]
    assert tick(tree) is Status.SUCCESS


def test_a_subtree_model_output_default_names_the_outer_key(tmp_path: Path) -> None:
    """As BT.CPP's tutorial t14: an output the instance does not remap writes the key its
    model's default names."""
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Sequence>
              <SubTree ID="Sub" name="s" state="{out_state}"/>
              <ScriptCondition code="out_result == 69 &amp;&amp; out_state == 'ACTIVE'"/>
            </Sequence>
          </BehaviorTree>
          <BehaviorTree ID="Sub">
            <Script code="result:=69; state:='ACTIVE'"/>
          </BehaviorTree>
          <TreeNodesModel>
            <SubTree ID="Sub">
              <output_port name="result" default="{out_result}"/>
              <output_port name="state"/>
            </SubTree>
          </TreeNodesModel>
        </root>
    """)
    tree = load(path)
    assert tick(tree) is Status.SUCCESS
    assert bb("/out_result") == 69


# --- what BT.CPP 4.10 refuses ------------------------------------------------------------------
def test_a_model_output_without_a_default_must_be_remapped(tmp_path: Path) -> None:
    """BT.CPP 4.10: a model port without a default is mandatory, outputs included."""
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Stage" name="only"/></BehaviorTree>
        {STAGE}
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, 'name="only"'),
                   "SubTree 'only' (Stage): missing required port 'result'", "remap it")


def test_an_empty_output_default_is_no_default(tmp_path: Path) -> None:
    """BT.CPP takes default="" for no default (defaultValueString().empty())."""
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main"><SubTree ID="Sub" name="s"/></BehaviorTree>
          <BehaviorTree ID="Sub"><WriteValue value="1" out="{r}"/></BehaviorTree>
          <TreeNodesModel><SubTree ID="Sub"><output_port name="r" default=""/></SubTree>
          </TreeNodesModel>
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, 'name="s"'),
                   "SubTree 's' (Sub): missing required port 'r'")


def test_two_tree_node_models_in_one_file_are_refused(tmp_path: Path) -> None:
    path = write(tmp_path, "file.xml", """
        <root BTCPP_format="4">
          <BehaviorTree ID="Main"><IsReady/></BehaviorTree>
          <TreeNodesModel><Action ID="IsReady"/></TreeNodesModel>
          <TreeNodesModel name="second"><Action ID="Busy"/></TreeNodesModel>
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, 'name="second"'),
                   "a second <TreeNodesModel> in one file", "reads only one")


@pytest.mark.parametrize("tree_id", ["My Tree", "a.b", "x:y", "Root"])
def test_a_tree_id_btcpp_refuses_is_refused(tmp_path: Path, tree_id: str) -> None:
    path = write(tmp_path, "file.xml", f"""
        <root BTCPP_format="4">
          <BehaviorTree ID="{tree_id}"><IsReady/></BehaviorTree>
        </root>
    """)
    assert_problem(error_of(path), path, line_of(path, "<BehaviorTree"),
                   f'<BehaviorTree ID="{tree_id}">', "BT.CPP refuses")
