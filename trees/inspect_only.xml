<?xml version="1.0"?>
<!-- Inspection with the same leaves and no manipulator motion: find the object, sweep the 90 deg
     of distinct views of a cuboid for one that crosses the threshold, share the pose with the
     manipulator (it only receives it), and survey the placement spots. -->
<root BTCPP_format="4" main_tree_to_execute="InspectOnly">
  <BehaviorTree ID="InspectOnly">
    <Sequence name="inspect_only">
      <DetectTarget name="find_object" robot="monitor" label="bottle" target="{target}"/>
      <SweepViewpoints name="best_view" robot="monitor" target="{target}" step_deg="15" span_deg="90"
                       n_samples="300" threshold="1e5" observation="{observation}" alpha_deg="{alpha_deg}"/>
      <SharePose name="report_pose" robot="manipulator" observation="{observation}"
                 object="{object}" object_global="{object_global}"/>
      <ChooseFreeSpot name="survey_spots" robot="monitor" spots="A;B" spot="{spot}" spot_position="{spot_position}"/>
    </Sequence>
  </BehaviorTree>
</root>
