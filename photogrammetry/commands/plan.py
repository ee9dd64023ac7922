"""``stereotrack plan``: predicted σE/σN/σU per ground cell, with and without the motion prior, before recording."""

from __future__ import annotations

from pathlib import Path

from photogrammetry.errors import InputError

NAME = "plan"
HELP = ("predicted precision (sigma E/N/U) per ground cell with and without the motion prior, and which cameras see "
        "a person there wholly; from a project, camera files or a rig description (docs/plan.md)")
EXAMPLE = "stereotrack plan --rig rig.toml --fps 25 --sigma-px 1 --out plan_out"


def add_arguments(parser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--project", type=Path, metavar="OUT", help="output folder of 'stereotrack run' (cameras, pose "
                     "covariance, ground, pixel sigma, frame rate and offset model from its stages)")
    src.add_argument("--camera", action="append", metavar="NAME=FILE[,FILE]",
                     help="a camera file as 'triangulate' reads it (repeat per camera); ground at --ground-u-m")
    src.add_argument("--rig", type=Path, help="rig description TOML (cameras not yet installed; docs/plan.md)")
    parser.add_argument("--out", type=Path, required=True, help="folder for plan.csv, plan.json, plan.png")
    parser.add_argument("--extent", metavar="E0,E1,N0,N1", help="grid extent (m, world frame); default: where any "
                        "camera sees a person wholly, within 40 m of the cameras")
    parser.add_argument("--cell-m", type=float, default=1.0, help="cell size (m, default 1)")
    parser.add_argument("--sigma-px", type=float, help="tracker pixel sigma (px); default the project's measured one "
                        "per camera, else 1 px (the tracker's median error on the ensemble test split)")
    parser.add_argument("--fps", type=float, help="video frame rate (frames/s); default the project's")
    parser.add_argument("--motion-sigma-mps2", type=float, help="constant-velocity prior sigma (m/s^2); default the "
                        "adjustment's")
    parser.add_argument("--track-s", type=float, default=10.0,
                        help="length of a pass through a cell over which the height and the prior act (s, default 10)")
    parser.add_argument("--height-sigma-m", type=float, help="prior sigma of the person's height (m); default the "
                        "adjustment's head prior (0.12)")
    parser.add_argument("--known-height-sigma-m", type=float, help="sigma (m) of the height a one-camera cell's walker"
                        " has from two cameras elsewhere; default what the grid's two-camera cells predict")
    parser.add_argument("--offset-sigma-m", type=float, help="time-correlated offset sigma per axis (m); default the "
                        "project's fit, else 0")
    parser.add_argument("--offset-tau-s", type=float, help="its correlation time (s); default the project's, else 1")
    parser.add_argument("--point-height-m", type=float, help="tracked point above the ground (m); default the "
                        "head-centre prior 1.60")
    parser.add_argument("--person-height-m", type=float, default=1.75, help="standing person's height (m)")
    parser.add_argument("--person-width-m", type=float, default=0.5, help="standing person's width (m)")
    parser.add_argument("--ground-u-m", type=float, default=0.0, help="ground height for --camera (m, default 0)")
    parser.add_argument("--check-trajectory", action="store_true",
                        help="with --project: the prediction at every trajectory epoch over the sigma it states")


def run(args) -> int:
    from dataclasses import replace

    import numpy as np

    from photogrammetry.planning import outputs
    from photogrammetry.planning.defaults import HEAD_POINT_HEIGHT_M, pixel_noise, track_model
    from photogrammetry.planning.grid import Person, plan_grid
    from photogrammetry.planning.rig import read_rig
    from photogrammetry.planning.site import site_from_camera_files, site_from_project

    if args.check_trajectory and args.project is None:
        raise InputError("--check-trajectory needs --project (a run with a trajectory)")
    if not args.out.parent.is_dir():
        raise InputError(f"{args.out}: the folder {args.out.parent} does not exist; create it first")
    for flag in ("cell_m", "track_s", "sigma_px", "fps", "height_sigma_m", "known_height_sigma_m", "offset_tau_s",
                 "point_height_m"):
        value = getattr(args, flag)
        if value is not None and not value > 0:
            raise InputError(f"--{flag.replace('_', '-')} {value}: must be > 0")
    if args.project is not None:
        site = site_from_project(args.project)
    elif args.rig is not None:
        site = read_rig(args.rig)
    else:
        site = site_from_camera_files(args.camera, args.ground_u_m)
    if args.sigma_px is not None:
        site = replace(site, sigma_px={})
    kwargs = {"motion_sigma_mps2": args.motion_sigma_mps2} if args.motion_sigma_mps2 is not None else {}
    track = track_model(site, args.fps, args.track_s, height_sigma_m=args.height_sigma_m,
                        offset_sigma_m=args.offset_sigma_m, offset_tau_s=args.offset_tau_s, **kwargs)
    person = Person(HEAD_POINT_HEIGHT_M if args.point_height_m is None else args.point_height_m,
                    args.person_height_m, args.person_width_m)
    noise = pixel_noise(args.sigma_px)
    e_m, n_m = _grid_axes(site, person, args.extent, args.cell_m)
    known = None if args.known_height_sigma_m is None else (args.known_height_sigma_m, args.known_height_sigma_m)
    grid = plan_grid(site, e_m, n_m, person, noise, track, known)
    args.out.mkdir(exist_ok=True)
    outputs.write_csv(args.out / "plan.csv", site, grid, person.point_height_m)
    facts = {"fps": track.fps, "track_epochs": track.n_epochs, "motion_sigma_mps2": track.motion_sigma_a_m_s2,
             "height_prior_m": list(track.height_prior_m), "height_epoch_sigma_m": track.height_epoch_sigma_m,
             "offset_sigma_m": track.offset_sigma_m, "offset_tau_s": track.offset_tau_s,
             "reference_bias_sigma_m": track.bias_sigma_m, "sigma_px_default": noise.sigma_px,
             "head_radius_sigma_m": noise.head_radius_sigma_m, "person": person.__dict__, "cell_m": args.cell_m,
             "one_camera_cells_height_sigma_m": grid.known_height_sigma_m}
    if args.check_trajectory:
        facts["check_trajectory"] = _check(site, args.project, noise, track)
    outputs.write_sidecar(args.out / "plan.json", site, facts)
    outputs.write_figure(args.out / "plan.png", site, grid)
    n_cams = np.vectorize(len, otypes=[int])(grid.cameras)
    s = outputs.sigmas(grid.cov_motion)[..., 3]
    lone = outputs.sigmas(grid.cov_lone_motion)[..., 3]
    print(f"{n_cams.size} cells of {args.cell_m:g} m: {int(np.sum(n_cams >= 2))} seen wholly by 2+ cameras, "
          f"{int(np.sum(n_cams == 1))} by one, {int(np.sum(n_cams == 0))} by none")
    for k, label in ((2, "2+ cameras"), (1, "one camera")):
        m = (n_cams >= 2) if k == 2 else (n_cams == 1)
        if m.any():
            print(f"  {label}: sigma_h with the motion prior median {100 * np.median(s[m]):.1f} cm "
                  f"(5-95 % {100 * np.percentile(s[m], 5):.1f}-{100 * np.percentile(s[m], 95):.1f} cm)")
    if (n_cams == 1).any():
        h = grid.known_height_sigma_m
        print(f"  one-camera cells: the height known to {100 * h[1]:.1f} cm (two-camera cells)" if h else
              "  one-camera cells: no two-camera cell measures the height; the prior's", end="")
        print(f"; a lone walker (height at the prior) median {100 * np.median(lone[n_cams == 1]):.1f} cm")
    if args.check_trajectory:
        check = facts["check_trajectory"]
        if check["sigma0_factor"] != 1.0:
            print(f"  the run scaled its sigma by sigma0 = {check['sigma0_factor']:.2f}; compared before that scaling")
        for key, summ in check.items():
            if isinstance(summ, dict) and summ.get("n"):
                print(f"  plan / stated sigma_h, {key}: median {summ['median']:.2f} (5-95 % {summ['p5']:.2f}-"
                      f"{summ['p95']:.2f}, n={summ['n']}, {100 * summ['within_20pct']:.0f} % within 20 %)")
    print(f"wrote {args.out / 'plan.csv'}, plan.json and plan.png (frame {site.frame}, {site.unit})")
    return 0


def _grid_axes(site, person, extent: str | None, cell_m: float):
    """Cell centres (E, N) in m: the given extent, else the cells any camera sees wholly on a coarse scan."""
    import numpy as np

    from photogrammetry.planning.grid import wholly_visible

    if extent is not None:
        try:
            e0, e1, n0, n1 = (float(v) for v in extent.split(","))
        except ValueError as exc:
            raise InputError(f"--extent {extent!r}: expected E0,E1,N0,N1 in m, e.g. -10,10,0,20") from exc
        if not (e1 > e0 and n1 > n0):
            raise InputError(f"--extent {extent!r}: needs E0 < E1 and N0 < N1")
    else:
        centres = np.array([-c.T_cam_world[:3, :3].T @ c.T_cam_world[:3, 3] for c in site.cameras])
        mid = centres.mean(axis=0)
        scan = np.arange(-40.0, 40.0 + 1e-9, 1.0)
        seen = [(mid[0] + de, mid[1] + dn) for dn in scan for de in scan
                if wholly_visible(site, mid[0] + de, mid[1] + dn, person)]
        if not seen:
            raise InputError(f"{site.source}: no camera sees a standing person wholly within 40 m; check the poses "
                             "or give --extent")
        pts = np.array(seen)
        e0, n0 = pts.min(axis=0) - 1.0
        e1, n1 = pts.max(axis=0) + 1.0
    cells = (e1 - e0) / cell_m * (n1 - n0) / cell_m
    if cells > 40000:
        raise InputError(f"{cells:.0f} cells: too many; give a larger --cell-m or a smaller --extent")
    return np.arange(e0 + cell_m / 2, e1, cell_m), np.arange(n0 + cell_m / 2, n1, cell_m)


def _check(site, project: Path, noise, track) -> dict:
    """Ratio summaries of the plan's σH over the trajectory's stated σH before its σ0 scaling, by camera count
    (``planning.validate``), and that factor."""
    import numpy as np

    from photogrammetry.planning.validate import compare_with_trajectory, ratio_summary

    c = compare_with_trajectory(site, project, noise, track)
    nv = np.vectorize(len, otypes=[int])(c.cameras)
    out = {}
    for tag, plan in (("plan with the motion prior", c.sigma_h_plan_m),
                      ("plan without the motion prior", c.sigma_h_plan_white_m)):
        for label, m in (("2+ cameras", nv >= 2), ("one camera", nv == 1)):
            out[f"{label}, {tag}"] = ratio_summary(plan[m], c.sigma_h_stated_m[m] / c.sigma0_factor)
    out["sigma0_factor"] = c.sigma0_factor
    return out
