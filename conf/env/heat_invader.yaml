# Heat Invader domain (paper eq. 1-2, sec. 6.2, Fig. 2): convection-diffusion, insulated walls.
# P = the paper's value, O = ours (the paper's supplement is unavailable). See pdrl/envs/heat_invader.py.
name: heat_invader
grid_size: 50              # P: 50 x 50 state grid
diffusivity: 0.01          # O: 1/Pe
dt: 0.1                    # O: env step (time units)
horizon: 50                # O: steps per episode (truncation)
comfort_threshold: 0.5     # O: T* (paper: a predefined threshold around comfort 0)
energy_cost: 0.1           # O: cost(u) = energy_cost * mean|u| + fan_cost * fan_on
fan_cost: 0.05             # O
fan_peak_speed: 0.5        # O: circulation psi ~ sin(pi x) sin(pi y), max face speed
fan_threshold: 0.5         # O: fan ON iff mean cooling > fan_threshold * max cooling (0.5)
invader_amplitude: 3.0     # O: peak heating rate of a Gaussian invader
invader_width: 0.12        # O: invader std
invader_speed: 0.1         # O: straight path, random heading, reflected at walls
min_invaders: 1            # O: invaders per episode ~ U{min..max}
max_invaders: 2            # O
invader_margin: 0.15       # O: start positions ~ U[margin, 1 - margin]^2
adapter: partition         # P: piecewise-constant adapter (eq. 4); or gaussian (eq. 3)
adapter_sigma: null        # O: gaussian width, null = 0.5 / sqrt(action_dim)
solver_method: exponential # O: exponential (exact diffusion) | euler
