<?xml version="1.0" encoding="UTF-8"?>
<!-- Built-in nodes only: a Fallback whose first child fails, then a Sequence that counts. -->
<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="count := 0"/>
      <Fallback>
        <AlwaysFailure/>
        <Script code="count += 1"/>
      </Fallback>
      <ScriptCondition code="count == 1"/>
      <SetBlackboard value="done" output_key="result"/>
    </Sequence>
  </BehaviorTree>
</root>
