"""Environment interactions per mass (ground, contacts): assembled only when a scene has them."""


def make_environment(builder, model, state, dt):
    """Return the environment hook for the solver, or None when the scene has none."""
    if builder.ground is None and builder.collisions is None:
        return None
    raise NotImplementedError("ground and collisions arrive with the contacts module")
