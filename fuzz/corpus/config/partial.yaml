search:
  v_max: 2.5
  kino_jss: {tau: 0.4, seed: 7}
map:
  window_size: [16, 16, 4.5]
local:
  bounds: {min: [-20, -20, -.inf], max: [20, 20, .inf]}
camera: {q_B_S: [1, 0, 0, 0], model: pinhole}
residual: {sparse: {selection: kmeans++}}
