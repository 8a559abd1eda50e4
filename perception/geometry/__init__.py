"""Frames, rotations and coordinate conversions with covariance (see docs/conventions.md).

* Rotations: Euler roll/pitch/yaw (R = Rz(yaw)·Ry(pitch)·Rx(roll), ZYX intrinsic) <-> rotation
  matrix <-> quaternion (x, y, z, w). Functions broadcast over leading array dimensions; plain
  Python scalars take a fast ``math`` path (they are used every control step).
* Poses: :class:`Pose` (a frame's position and local-to-parent rotation) and :class:`Mount`
  (a camera on a gimbal at an offset on the body, FLU).
* Radar spherical (SPEC §4): the vector ``(rho, theta, phi)`` with ``theta`` the polar angle
  from the zenith and ``phi`` the azimuth from +x towards +y; covariances are in that order.
* Camera spherical: ``(range, azimuth, elevation)`` in the OpenCV camera frame, azimuth =
  atan2(x, z), elevation = atan2(-y, hypot(x, z)); ``range`` is the Euclidean distance.
* Covariance propagation by the analytic Jacobian and by the unscented transform (filterpy's
  ``MerweScaledSigmaPoints``).
* Geodetic <-> local ENU/NED through pymap3d around a :class:`GeodeticOrigin`, and the flat-earth
  small-distance formula kept for comparison only.
"""

from perception.geometry.arrays import ArrayLike
from perception.geometry.covariance import (
    camera_rae_to_xyz_cov,
    camera_rae_to_xyz_ut,
    jacobian_covariance,
    spherical_to_cartesian_cov,
    spherical_to_cartesian_ut,
    unscented_transform,
)
from perception.geometry.geodetic import (
    WGS84_A,
    WGS84_E2,
    GeodeticOrigin,
    enu_to_geodetic,
    enu_to_ned,
    flat_earth_enu_to_geodetic,
    flat_earth_geodetic_to_enu,
    geodetic_to_enu,
    geodetic_to_ned,
    ned_to_enu,
    ned_to_geodetic,
)
from perception.geometry.poses import R_FLU_FROM_OPTICAL, Mount, Pose, camera_pose
from perception.geometry.rotations import (
    euler_rate_matrix_world,
    euler_to_matrix,
    euler_to_quat,
    matrix_to_euler,
    matrix_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_to_euler,
    quat_to_matrix,
    skew,
    slerp,
    wrap_angle,
)
from perception.geometry.spherical import (
    camera_rae_jacobian,
    camera_rae_to_xyz,
    camera_xyz_to_rae,
    cartesian_to_spherical,
    direction_to_azel,
    spherical_jacobian,
    spherical_to_cartesian,
)

__all__ = [
    "ArrayLike",
    "R_FLU_FROM_OPTICAL",
    "WGS84_A",
    "WGS84_E2",
    "GeodeticOrigin",
    "Mount",
    "Pose",
    "camera_pose",
    "camera_rae_jacobian",
    "camera_rae_to_xyz",
    "camera_rae_to_xyz_cov",
    "camera_rae_to_xyz_ut",
    "camera_xyz_to_rae",
    "cartesian_to_spherical",
    "direction_to_azel",
    "enu_to_geodetic",
    "enu_to_ned",
    "euler_rate_matrix_world",
    "euler_to_matrix",
    "euler_to_quat",
    "flat_earth_enu_to_geodetic",
    "flat_earth_geodetic_to_enu",
    "geodetic_to_enu",
    "geodetic_to_ned",
    "jacobian_covariance",
    "matrix_to_euler",
    "matrix_to_quat",
    "ned_to_enu",
    "ned_to_geodetic",
    "quat_conjugate",
    "quat_multiply",
    "quat_to_euler",
    "quat_to_matrix",
    "skew",
    "slerp",
    "spherical_jacobian",
    "spherical_to_cartesian",
    "spherical_to_cartesian_cov",
    "spherical_to_cartesian_ut",
    "unscented_transform",
    "wrap_angle",
]
