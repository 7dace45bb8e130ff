"""pmsgp: the PMSGP grasping harness in Python.

The same piles, camera, gripper, protocol and result files as the ``pmsgp`` command line, with
your own policy as a Python callable::

    import pmsgp

    def centre_grasp(obs: pmsgp.Observation) -> pmsgp.ImageGrasp | None:
        view = obs.render()
        h, w = view.depth.shape
        return pmsgp.ImageGrasp(x=w / 2, y=h / 2, width=40.0, angle=0.0)

    metrics = pmsgp.run("scenes/mid-clutter.toml", centre_grasp, trials=2, out="out/centre")
    print(metrics["gsr_paper"]["value"])

Single piles and grasps: :class:`Scene`, :class:`Pile` (``observe``, ``execute``,
``execute_world``). Built-in policies: :class:`BuiltinPolicy` and :data:`POLICIES`; built-in
detectors on a crop: :class:`Detector`; a detector's Acc on a dataset split, yours included
as a callable: :func:`accuracy`. A thin Gymnasium-style environment: :mod:`pmsgp.env`.
"""

from ._pmsgp import (
    DETECTORS,
    POLICIES,
    Detector,
    BuiltinPolicy,
    ImageGrasp,
    InputError,
    InternalError,
    Observation,
    Outcome,
    Pile,
    PmsgpError,
    Policy,
    PolicyError,
    Scene,
    View,
    __version__,
    accuracy,
    ort_provider,
    run,
    trial_seed,
    use_ort_provider,
)

__all__ = [
    "DETECTORS",
    "POLICIES",
    "Detector",
    "BuiltinPolicy",
    "ImageGrasp",
    "InputError",
    "InternalError",
    "Observation",
    "Outcome",
    "Pile",
    "PmsgpError",
    "Policy",
    "PolicyError",
    "Scene",
    "View",
    "__version__",
    "accuracy",
    "ort_provider",
    "run",
    "trial_seed",
    "use_ort_provider",
]
