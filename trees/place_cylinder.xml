<?xml version="1.0"?>
<!-- One placing trial: a person hands over the cylinder, the placing skill runs, ground truth
     judges it. Override any port below from the command line, e.g. (see the README)
       placing-bt run trees/place_cylinder.xml with set method=pca and set in_hand_deg=30 -->
<root BTCPP_format="4" main_tree_to_execute="PlaceCylinder">
  <include path="lib/place.xml"/>

  <BehaviorTree ID="PlaceCylinder">
    <Sequence name="trial">
      <SimHandover name="handover" object="{object}" in_hand_deg="{in_hand_deg}"
                   arm_pose="{arm_pose}" seed="{seed}" sensor="{sensor}"
                   physics="{physics}"/>
      <SubTree ID="Place" name="place" method="{method}" weights="{weights}"
               detector="{detector}" threshold="{threshold}" speed="{speed}" retract="0.1"/>
      <CheckPlacement name="check_placement" settle="1.0"/>
    </Sequence>
  </BehaviorTree>

  <TreeNodesModel>
    <SubTree ID="PlaceCylinder">
      <input_port name="object" type="str" default="cylinder">object from the catalogue</input_port>
      <input_port name="in_hand_deg" type="float" default="0">in-hand rotation about the pad normal, deg</input_port>
      <input_port name="arm_pose" type="str" default="0">placing arm pose (name or index)</input_port>
      <input_port name="seed" type="int" default="0">sensor noise seed of the trial</input_port>
      <input_port name="sensor" type="str" default="realistic">sensor-and-grasp profile: realistic or ideal (docs/SENSOR_MODEL.md)</input_port>
      <input_port name="physics" type="str" default="reference">physics settings: reference (every published table), fast or kinematic-arm (opt-in; docs/SIMULATION.md)</input_port>
      <input_port name="method" type="str" default="placenet-tactile">estimator (oracle: motion capture, the upper bound)</input_port>
      <input_port name="weights" type="str" default="shipped">weights file for placenet-*</input_port>
      <input_port name="detector" type="str" default="tactile">contact detector: tactile or ft</input_port>
      <input_port name="threshold" type="float" default="0.01">tactile contact threshold</input_port>
      <input_port name="speed" type="float" default="0.029">descent speed, m/s</input_port>
    </SubTree>
  </TreeNodesModel>
</root>
