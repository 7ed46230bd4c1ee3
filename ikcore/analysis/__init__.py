"""Analysis for the viewer and the lecture: reachable / infeasible regions, every solution of a
target, configuration-space sections, singularities and manipulability, continuity helpers.

Pure numpy, no GL. Modules:

* :mod:`~ikcore.analysis.workspace` — the best description of a site's reachable set and
  ``reachability_query`` on it, built from
  :mod:`~ikcore.analysis.two_link_region` (exact 2-link region: annulus cut by limits),
  :mod:`~ikcore.analysis.reach_map2d` (sampled 2D maps with outlines, dexterity, IK-checked cells),
  :mod:`~ikcore.analysis.reach_voxels` (sampled 3D voxels) and
  :mod:`~ikcore.analysis.reach_sampling` (random configurations, binning)
* :mod:`~ikcore.analysis.solutions` — analytic branches, batched multi-start + clustering
* :mod:`~ikcore.analysis.self_motion` — discrete vs connected solutions (null-space walks)
* :mod:`~ikcore.analysis.cspace` — error heatmaps over two DOF, singular curves, solver paths,
  the line section θ0 + c·θ*
* :mod:`~ikcore.analysis.manipulability` — singular values, condition number, Yoshikawa measure,
  velocity ellipsoids, dependent columns
* :mod:`~ikcore.analysis.continuity` — branch-jump detection between frames

Conventions: planar models move in the x–z plane with angles measured from +z towards +x (the
lecture's); lengths in metres, angles in radians; "wrapped" differences take revolute entries
modulo 2π unless their limits span less than 2π.
"""

from ._common import config_delta, config_distance, contour, planar_geometry, wrap_angle
from .continuity import (
    DEFAULT_JUMP_THRESHOLD,
    BranchJump,
    detect_branch_jump,
    find_branch_jumps,
    nearest_solution,
)
from .cspace import CSpaceMap, LineSection, cspace_map, cspace_path, default_range, line_section
from .manipulability import Manipulability, manipulability
from .reach_map2d import (
    CELL_IK_REACHED,
    CELL_NOT_SAMPLED,
    CELL_SAMPLED,
    CELL_UNREACHABLE,
    ReachMap2D,
    enclosed_cells,
    reach_extent,
    reachability_map_2d,
    verify_empty_cells,
)
from .reach_sampling import sample_site_points
from .reach_voxels import ReachVoxels, reachability_voxels
from .self_motion import Connectivity, is_connected, null_space_walk
from .solutions import (
    DEFAULT_CLUSTER_TOL,
    Solution,
    SolutionSet,
    analytic_solutions,
    find_solutions,
    fit_to_limits,
)
from .two_link_region import Arc, TwoLinkRegion, two_link_region
from .workspace import ReachQuery, reachability_query, workspace

__all__ = [
    "CELL_IK_REACHED",
    "CELL_NOT_SAMPLED",
    "CELL_SAMPLED",
    "CELL_UNREACHABLE",
    "DEFAULT_CLUSTER_TOL",
    "DEFAULT_JUMP_THRESHOLD",
    "Arc",
    "BranchJump",
    "CSpaceMap",
    "Connectivity",
    "LineSection",
    "Manipulability",
    "ReachMap2D",
    "ReachQuery",
    "ReachVoxels",
    "Solution",
    "SolutionSet",
    "TwoLinkRegion",
    "analytic_solutions",
    "config_delta",
    "config_distance",
    "contour",
    "cspace_map",
    "cspace_path",
    "default_range",
    "detect_branch_jump",
    "enclosed_cells",
    "find_branch_jumps",
    "find_solutions",
    "fit_to_limits",
    "is_connected",
    "line_section",
    "manipulability",
    "nearest_solution",
    "null_space_walk",
    "planar_geometry",
    "reach_extent",
    "reachability_map_2d",
    "reachability_query",
    "reachability_voxels",
    "sample_site_points",
    "two_link_region",
    "verify_empty_cells",
    "workspace",
    "wrap_angle",
]
