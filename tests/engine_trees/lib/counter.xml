<?xml version="1.0" encoding="UTF-8"?>
<!-- A library subtree: adds step to total. -->
<root BTCPP_format="4">
  <BehaviorTree ID="AddStep">
    <Script code="total := total + step"/>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="AddStep">
      <input_port name="step" type="int"/>
      <inout_port name="total" type="int"/>
    </SubTree>
  </TreeNodesModel>
</root>
