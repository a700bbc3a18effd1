"""Where cameras enter the deployment: anything with :meth:`Cameras.frames`.

The control process asks for the two views' newest frames after each search step and sends
them to the decision process, which segments them. :class:`ModelCameras` renders the model's
data: the simulated scene (``sim``), or the kinematic twin mirrored from a real arm (``ur``,
until real cameras are plugged in). Rendering a simulated camera is the camera's own time, not
the control loop's (``simulated``: the loop pauses its clock around it); a real camera that
streams on its own hardware returns its newest frames at once and is not simulated.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray


class Cameras(Protocol):
    """The two search cameras as the control process sees them."""

    simulated: bool
    """Whether a frame is computed here (the control loop's clock pauses around it)."""

    def frames(self) -> NDArray[np.uint8]:
        """The newest frame of each camera, (n_cameras, H, W, 3) RGB uint8, in the order and at
        the size the U-Net was trained on (``names.CAMERAS``, 64×64 for the shipped one)."""
        ...


class ModelCameras:
    """The assembly env's two cameras rendering its model's data now."""

    simulated = True

    def __init__(self, env: Any) -> None:
        if env.search.cameras is None:
            raise ValueError("the search stage has no cameras (observation must be 'tri-modal')")
        self.env = env

    def frames(self) -> NDArray[np.uint8]:
        out: NDArray[np.uint8] = np.ascontiguousarray(self.env.search.cameras.rgb(self.env.data))
        return out


__all__ = ["Cameras", "ModelCameras"]
