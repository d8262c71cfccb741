# yaml-language-server: $schema=site.schema.json
# The simulated lab of the paper's third experiment (Kameyama et al. 2025, §5.3).
# Global frame 'map'; metres and radians throughout.
name: sim_lab
frame_id: map
robots:
  monitor:
    role: monitor
    # Camera optical frame (z forward, x right, y down) looking along the base's +x and pitched
    # 20 deg down, 10 cm ahead of the base origin and 60 cm above the floor, so that table tops
    # (0.25 m) are seen well inside the depth sensor's grazing-angle limit.
    camera_to_base: {x_m: 0.10, y_m: 0.0, z_m: 0.60, roll_rad: -1.9198622, pitch_rad: 0.0, yaw_rad: -1.5707963}
    start_pose: {x_m: 0.0, y_m: 2.7, yaw_rad: -1.5707963}
    # The simulated monitor's localiser errs by 5 mm per axis and 5 mrad in heading (5 mm more at
    # the 1 m view radius): an object it places is off by about 7 mm per axis. Grasps use it.
    localisation_sd_m: 0.007
    # Base paths keep the base's centre this far (plus 5 cm) from the tables: a mecanum base
    # about 0.35 m square (an assumed size; the paper gives none), seen from above as a circle.
    footprint_radius_m: 0.25
  manipulator:
    role: manipulator
    gripper_max_opening_m: 0.09
    # Vstone AMIR 740 five-axis arm, its base frame 0.10 m above the floor at the robot's centre;
    # grasp and place base poses come from its inverse kinematics (target on the arm's radial line).
    arm: {model: amir740, mount: {x_m: 0.0, y_m: 0.0, z_m: 0.10}}
    start_pose: {x_m: 0.0, y_m: 0.0, yaw_rad: 1.5707963}
    footprint_radius_m: 0.25  # as the monitor's (assumed)
placement_spots:
  A: {x_m: 1.2, y_m: 0.0, z_m: 0.25}
  B: {x_m: 1.2, y_m: 0.8, z_m: 0.25}
# Static obstacles base paths go around (global frame). `--sim` adds the scene's tables, so
# the simulated lab's work and spot tables need not be repeated here.
obstacles: []
calibration:
  # From the simulated D435 of issue 20 (docs/sim_camera.md), pooled over eight placements of the
  # bottle: `spotter calibrate --sim --seeds 0-7 --samples 300` (20 min on the shared machine;
  # 300 samples a view, the paper took 1000). D measured as cooperative_pick_place.xml's
  # find_view measures it (covariance=robust canonical=true effective_n=true tails=true). The
  # bottle is a cylinder: D over (diameter, height), cm^-4 (as cm^-6 at the same geometric-mean
  # spread: D^(3/2)). Views at 0/30/60/90 deg from where the monitor first saw it:
  #   12 clear views (not refused): D = 4.25e4 to 1.10e5 cm^-4;
  #   14 views of the bottle refused as occluded or truncated: 2.7 to 1.39e5 cm^-4 (the carton
  #   hides it at 30 deg: D 3-7 cm^-4, or no fit at all); 3 views at 30 deg whose samples were
  #   of another object 0.27-0.29 m away, fitted as a box (3.0e5-5.7e5 cm^-6).
  # Each placement's own suggestion (just below its best certifiable view) ran from 3.25e6
  # (seed 6) to 1.85e7 cm^-6 (seed 0, the single-placement figure this file had before): one
  # placement's threshold is out of reach at others. The pooled suggestion is their 10 %
  # quantile, 6.31e6 cm^-6: a sweep of the bottle compares with 6.31e6^(2/3) = 3.41e4 cm^-4.
  # Tail kappa 0.257 (the sample-weighted mean over all 29 views with a D). The paper's
  # threshold was 1e6 cm^-6, its best view 1.09e6. Seed 7 lost its 60 and 90 deg views to the
  # loaded machine (the world's snapshot timed out); they are left out.
  d_threshold_cm6: 6.31e+6  # the sign makes it a number in YAML 1.1 readers too (PyYAML), not only 1.2 (editors)
  tail_kappa: 0.257
  cuboid_method: depth  # the monitor's method these figures were measured with (runs check it)
# The simulated perception chain runs at 3-15 frames/s on a shared 2-core machine (a D435 gives
# 30): a 1000-sample view can take 5-6 minutes there, beyond the 300 s default.
command_timeouts_s: {collect_shape_samples: 1200.0}
zenoh:
  prefix: spotter
  router: tcp/127.0.0.1:7447   # `spotter router` listens here; agents, runs and viewers connect as clients
  # (`spotter run --sim` starts a router of its own on a free port and ignores this)
  lease_s: 1.0
  request_timeout_s: 2.0
