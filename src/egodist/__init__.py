"""egodist: how far away each person is, from one ordinary RGB camera.

Quick start::

    import egodist
    result = egodist.estimate("photo.jpg", camera="xtion-pro")
    for person in result.people:
        print(person.index, person.depth_m, person.reason)
"""

from egodist.camera import Camera, CameraError, CameraModel, HfovCamera
from egodist.distance.equation1 import Alignment, Equation1
from egodist.distance.methods import Method
from egodist.distance.profiles import XTION_PRO, Profile, load_profile, resolve_camera, save_profile
from egodist.errors import EgodistError, OutputError
from egodist.estimator import Estimator, estimate
from egodist.pose.movenet import ModelError
from egodist.results import ImageResult, PersonDistance
from egodist.sources.base import SourceError
from egodist.sources.images import ImageError

__version__ = "0.1.0"

__all__ = ["estimate", "Estimator", "ImageResult", "PersonDistance", "Method", "Camera", "CameraModel",
           "HfovCamera", "Equation1", "Alignment", "Profile", "XTION_PRO", "resolve_camera", "load_profile",
           "save_profile",
           "EgodistError", "CameraError", "ImageError", "ModelError", "SourceError", "OutputError", "__version__"]
