<?xml version="1.0" encoding="UTF-8"?>
<!-- Built-in nodes only: an included SubTree, used twice with remapped ports. -->
<root BTCPP_format="4" main_tree_to_execute="Main">
  <include path="lib/counter.xml"/>
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="sum := 1"/>
      <SubTree ID="AddStep" step="2" total="{sum}"/>
      <SubTree ID="AddStep" step="4" total="{sum}"/>
      <ScriptCondition code="sum == 7"/>
    </Sequence>
  </BehaviorTree>
</root>
