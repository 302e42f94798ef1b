# PDE Model domain (paper sec. 6.1, Fig. 1): 2D heat equation, T = 0 on the walls.
# Every key but name is a field of PDEModelParams (pdrl/envs/pde_model.py), documented and
# range-checked there (P = the paper's value, O = ours); the values restate its defaults.
name: pde_model
grid_size: null
diffusivity: 0.1
dt: 0.05
horizon: 50
action_cost: 0.01
num_bumps: 3
bump_amplitude: 1.0
bump_width_min: 0.1
bump_width_max: 0.2
bump_margin: 0.2
adapter: partition
adapter_sigma: null
solver_method: exponential
