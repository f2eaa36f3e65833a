"""Horizon-wide nets: nets trained on the whole input sequence ``u_0 … u_{N-1}``, applied
in closed loop by their first input."""

from empc.exceptions import ArgumentError, DimensionError, InvalidValueError
from empc.validation import as_count

from .train import TrainedNets

__all__ = ["first_input_policy"]


def first_input_policy(nets, i, nu):
    """The closed-loop policy of net ``i`` of horizon-wide nets: its first ``nu`` outputs.

    A net trained on ``label_by_lookup(..., outputs="sequence")`` predicts
    ``[u_0; …; u_{N-1}]`` (``N·nu`` outputs); the MPC applies ``u_0`` only.

    Parameters
    ----------
    nets : TrainedNets
    i : int
        Which net.
    nu : int
        Inputs of the system; must divide the nets' output width.

    Returns
    -------
    callable
        Maps states (T, nx) to inputs (T, nu), as :func:`empc.simulate.simulate` expects.

    Raises
    ------
    ArgumentError
        If ``nets`` is not a :class:`TrainedNets`.
    DimensionError
        If ``nu`` does not divide the output width.
    InvalidValueError
        If ``i`` is not the index of one of the nets.
    """
    if not isinstance(nets, TrainedNets):
        raise ArgumentError(f"nets must be learn.TrainedNets, got {type(nets).__name__}")
    nu = as_count(nu, "nu", minimum=1)
    if nets.widths[-1] % nu:
        raise DimensionError(f"nu = {nu} does not divide the nets' {nets.widths[-1]} outputs")
    i = as_count(i, "i")
    if i >= len(nets):  # reported now, not at the policy's first call
        raise InvalidValueError(f"i must be below the number of nets, {len(nets)}, got {i}")

    def policy(x):
        return nets.predict(i, x)[..., :nu]

    return policy
