"""The error a simulation raises when its state leaves the finite range (its own module, so that
code reporting it, such as the viewer, need not import the simulation)."""


class SimulationBlowUp(RuntimeError):
    """A position became non-finite or ran away; the message names the step, mass and links."""
