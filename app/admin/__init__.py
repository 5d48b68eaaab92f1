"""The experimenter's side: dashboard login and sessions, study controls, exclusions.

`auth` and `control` are plain modules (no web imports); the HTTP routes are in
`app/api/routes/admin*.py`, their dependencies in `app.api.admin_deps`.
"""
