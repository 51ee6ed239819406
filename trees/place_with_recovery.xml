<?xml version="1.0"?>
<!-- One placing trial with the recovering skill (lib/place_safe.xml): a person hands over the
     object, PlaceSafe runs, ground truth judges it. The fault suite (faults/) runs here.
       placing-bt run trees/place_with_recovery.xml with set method=pca and set in_hand_deg=30
       placing-bt inject trees/place_with_recovery.xml faults/descent_table_removed.toml -->
<root BTCPP_format="4" main_tree_to_execute="PlaceWithRecovery">
  <include path="lib/place_safe.xml"/>

  <BehaviorTree ID="PlaceWithRecovery">
    <Sequence name="trial">
      <SimHandover name="handover" object="{object}" in_hand_deg="{in_hand_deg}"
                   arm_pose="{arm_pose}" seed="{seed}" sensor="{sensor}"
                   physics="{physics}"/>
      <SubTree ID="PlaceSafe" name="place" method="{method}" fallback_method="{fallback_method}"
               weights="{weights}" detector="{detector}" threshold="{threshold}"
               speed="{speed}" retract="0.1"/>
      <CheckPlacement name="check_placement" settle="1.0"/>
    </Sequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="PlaceWithRecovery">
      <input_port name="object" type="str" default="cylinder">object from the catalogue</input_port>
      <input_port name="in_hand_deg" type="float" default="0">in-hand rotation about the pad normal, deg</input_port>
      <input_port name="arm_pose" type="str" default="0">placing arm pose (name or index)</input_port>
      <input_port name="seed" type="int" default="0">sensor noise seed of the trial</input_port>
      <input_port name="sensor" type="str" default="realistic">sensor-and-grasp profile: realistic or ideal (docs/SENSOR_MODEL.md)</input_port>
      <input_port name="physics" type="str" default="reference">physics settings: reference (every published table), fast or kinematic-arm (opt-in; docs/SIMULATION.md)</input_port>
      <input_port name="method" type="str" default="placenet-tactile">primary estimator</input_port>
      <input_port name="fallback_method" type="str" default="pca">estimator when the primary's estimate is invalid</input_port>
      <input_port name="weights" type="str" default="shipped">weights file for placenet-*</input_port>
      <input_port name="detector" type="str" default="tactile">contact detector: tactile or ft</input_port>
      <input_port name="threshold" type="float" default="0.01">tactile contact threshold</input_port>
      <input_port name="speed" type="float" default="0.029">descent speed, m/s</input_port>
    </SubTree>
  </TreeNodesModel>
</root>
