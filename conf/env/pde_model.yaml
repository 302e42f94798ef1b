# PDE Model domain (paper sec. 6.1, Fig. 1): 2D heat equation, T = 0 on the walls.
# P = the paper's value, O = ours (the paper's supplement is unavailable). See pdrl/envs/pde_model.py.
name: pde_model
grid_size: null        # O: null = sqrt(action_dim), i.e. state grid == action grid d x d (P)
diffusivity: 0.1       # O: alpha
dt: 0.05               # O: env step (time units)
horizon: 50            # O: steps per episode (truncation)
action_cost: 0.01      # O: lambda in r = -mean T^2 - lambda mean u^2
num_bumps: 3           # O: Gaussian bumps in the initial field and in the disturbance S_o
bump_amplitude: 1.0    # O: bump amplitudes ~ U[-A, A], each field rescaled to max |.| <= A
bump_width_min: 0.1    # O: bump std ~ U[min, max]
bump_width_max: 0.2    # O
bump_margin: 0.2       # O: bump centres ~ U[margin, 1 - margin]^2
adapter: partition     # P: piecewise-constant adapter (eq. 4); or gaussian (eq. 3)
adapter_sigma: null    # O: gaussian width, null = 0.5 / sqrt(action_dim)
solver_method: exponential  # O: exponential (exact in time) | euler
