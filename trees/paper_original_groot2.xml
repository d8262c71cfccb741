<?xml version="1.0" encoding="UTF-8"?>
<!-- trees/paper_original.xml as a Groot2 project: the same leaves with the same ports, split into
     two subtrees, saved the way Groot2 saves (no main_tree_to_execute: the main tree is the one no
     other includes; a TreeNodesModel; _description attributes). tests/test_btcpp_loading.py checks
     that it runs exactly as the plain file does. -->
<root BTCPP_format="4">
  <BehaviorTree ID="PaperOriginal" _description="the paper's task, as the paper decided it">
    <Sequence name="paper_original">
      <SubTree ID="FindObject" name="find_object" object_global="{=}"/>
      <SubTree ID="PickAndPlace" name="pick_and_place" _autoremap="true"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="FindObject" _description="monitor: find the bottle, sweep views until D reaches 1e6 cm^-6, share the pose">
    <Sequence>
      <DetectTarget name="detect_target" robot="monitor" label="bottle" min_score="0.5" target="{target}"/>
      <SweepViewpoints name="sweep_viewpoints" robot="monitor" target="{target}"
                       radius_m="1.0" step_deg="10" start_deg="0" span_deg="360"
                       n_samples="1000" threshold="1e6" criterion="D"
                       observation="{observation}" alpha_deg="{alpha_deg}"/>
      <SharePose name="share_pose" robot="manipulator" observation="{observation}"
                 object="{object}" object_global="{object_global}"/>
    </Sequence>
  </BehaviorTree>
  <BehaviorTree ID="PickAndPlace" _description="grasp across the short edge, place on the vacant spot, verify">
    <Sequence>
      <GraspShortEdge name="grasp_short_edge" robot="manipulator" object="{object_global}"
                      max_opening_m="0.09" margin_m="0.01" standoff_m="0.35"/>
      <ChooseFreeSpot name="choose_free_spot" robot="monitor" spots="A;B" radius_m="0.2"
                      spot="{spot}" spot_position="{spot_position}"/>
      <PlaceObject name="place_object" robot="manipulator" spot_position="{spot_position}" object="{object_global}" standoff_m="0.35"/>
      <VerifyPlacement name="verify_placement" robot="monitor" spot="{spot}" spot_position="{spot_position}"
                       label="bottle" tolerance_m="0.05"/>
    </Sequence>
  </BehaviorTree>
  <TreeNodesModel>
    <SubTree ID="FindObject">
      <output_port name="object_global">the bottle's cuboid in the map frame (metres)</output_port>
    </SubTree>
    <SubTree ID="PickAndPlace"/>
  </TreeNodesModel>
</root>
