<?xml version="1.0" encoding="UTF-8"?>
<!-- Built-in nodes only: RetryUntilSuccessful around a condition that holds on the third try,
     pre/post conditions and a Sleep on the tree's clock. -->
<root BTCPP_format="4" main_tree_to_execute="Main">
  <BehaviorTree ID="Main">
    <Sequence>
      <Script code="tries := 0"/>
      <RetryUntilSuccessful num_attempts="5">
        <ScriptCondition code="tries >= 3" _onFailure="tries += 1"/>
      </RetryUntilSuccessful>
      <Sleep msec="30" _post="slept := true"/>
      <AlwaysFailure _skipIf="slept == true"/>
      <ScriptCondition code="tries == 3 &amp;&amp; slept"/>
    </Sequence>
  </BehaviorTree>
</root>
