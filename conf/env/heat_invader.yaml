# Heat Invader domain (paper eq. 1-2, sec. 6.2, Fig. 2): convection-diffusion, insulated walls.
# Every key but name is a field of HeatInvaderParams (pdrl/envs/heat_invader.py), documented and
# range-checked there (P = the paper's value, O = ours); the values restate its defaults.
name: heat_invader
grid_size: 50
diffusivity: 0.01
dt: 0.1
horizon: 50
comfort_threshold: 0.5
energy_cost: 0.1
fan_cost: 0.05
fan_peak_speed: 0.5
fan_threshold: 0.5
invader_amplitude: 3.0
invader_width: 0.12
invader_speed: 0.1
min_invaders: 1
max_invaders: 2
invader_margin: 0.15
adapter: partition
adapter_sigma: null
solver_method: exponential
