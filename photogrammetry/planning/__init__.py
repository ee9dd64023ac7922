"""``stereotrack plan``: the precision a camera layout will give, per ground cell, before anything is recorded.

``precision`` (the covariance of the tracked point at one place), ``site`` (cameras, their pose covariance,
the ground plane and the noise from a project or camera files), ``rig`` (a rig description TOML),
``grid`` (visibility and the per-cell prediction), ``defaults`` (the adjustment's defaults as the plan uses
them), ``outputs`` (CSV, JSON sidecar, map figure) and
``validate`` (the prediction against an adjusted trajectory's stated σ). See ``docs/plan.md``.
"""
