<?xml version="1.0"?>
<!-- The paper's task exactly as the paper decided it (Kameyama et al. 2025, §5.3): the monitor
     finds the bottle, sweeps views on a 1 m circle in 10 degree steps until the point estimate of
     D reaches the paper's 1e6 cm^-6 (1000 samples a view), shares the pose; the manipulator
     grasps across the short edge; the monitor picks the vacant spot (nothing within 20 cm); the
     manipulator places; the monitor verifies. For reproduction; trees/cooperative_pick_place.xml
     decides with confidence and is what `make demo` runs. -->
<root BTCPP_format="4" main_tree_to_execute="PaperOriginal">
  <BehaviorTree ID="PaperOriginal">
    <Sequence name="paper_original">
      <DetectTarget name="detect_target" robot="monitor" label="bottle" min_score="0.5" target="{target}"/>
      <SweepViewpoints name="sweep_viewpoints" robot="monitor" target="{target}"
                       radius_m="1.0" step_deg="10" start_deg="0" span_deg="360"
                       n_samples="1000" threshold="1e6" criterion="D"
                       observation="{observation}" alpha_deg="{alpha_deg}"/>
      <SharePose name="share_pose" robot="manipulator" observation="{observation}"
                 object="{object}" object_global="{object_global}"/>
      <GraspShortEdge name="grasp_short_edge" robot="manipulator" object="{object_global}"
                      max_opening_m="0.09" margin_m="0.01" standoff_m="0.35"/>
      <ChooseFreeSpot name="choose_free_spot" robot="monitor" spots="A;B" radius_m="0.2"
                      spot="{spot}" spot_position="{spot_position}"/>
      <PlaceObject name="place_object" robot="manipulator" spot_position="{spot_position}" object="{object_global}" standoff_m="0.35"/>
      <VerifyPlacement name="verify_placement" robot="monitor" spot="{spot}" spot_position="{spot_position}"
                       label="bottle" tolerance_m="0.05"/>
    </Sequence>
  </BehaviorTree>
</root>
