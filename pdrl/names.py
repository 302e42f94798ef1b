"""The choices of the config's string settings, importable without torch (so ``pdrl.run``
can reject a bad value before it imports torch, torchrl or wandb). The modules that implement
each choice import their tuple from here."""

ENV_NAMES = ("pde_model", "heat_invader")  # pdrl.envs.ENVS
ENCODER_KINDS = ("auto", "mlp", "cnn")  # pdrl.agents.encoders
CRITIC_KINDS = ("field", "concat")  # pdrl.agents.critic
DESCRIPTOR_FEATURES = ("raw", "fourier")  # pdrl.agents.actors.DescriptorFeatures
NOISE_KINDS = ("gaussian", "ou")  # pdrl.agents.exploration
