# cotransport_v1 defaults, spelled out (every key is optional; an unknown key is an error).
map: paper_1
robots: 2
table_mass: 0.4          # kg
timestep: 0.002          # s, physics step
substeps: 5              # physics steps per 10 ms control tick
max_cycles: 15000        # control ticks (150 s)
cameras: true
camera_rate_hz: 15.0
camera_width: 320
camera_height: 240
depth_range: [0.3, 4.0]  # m
goal_tolerance: 0.10     # m
goal_yaw_tolerance: 0.25 # rad
fall_height: 0.2         # m
fall_tilt: 0.7           # rad
grasp_break_distance: 0.02  # m
terminate_on_collision: true
reward:
  progress: 10.0
  sync: 0.1
  tilt: 0.1
  collision: 1.0
  fall: 10.0
  effort: 0.0001
faults:
  plain_floor: false
  camera_blackouts: []
  encoder_noise_std: 0.0
  foot_slip: []
  moved_obstacles: []
  image_noise_std: 0.0
  depth_noise_std: 0.0
  motion_blur: false
