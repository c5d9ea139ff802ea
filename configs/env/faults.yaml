# The paper's failure cases as faults: a 5 s camera blackout, encoder noise, noisy images.
map: paper_1
faults:
  camera_blackouts: [[10.0, 15.0]]
  encoder_noise_std: 0.001
  image_noise_std: 4.0
  depth_noise_std: 0.005
  motion_blur: true
