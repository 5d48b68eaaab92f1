"""The experimenter's side: dashboard login and sessions (`auth`), exclusions (`control`), and
the dashboard's pages as the API sends them (`present`: the results' records with links).

Plain modules (no web imports); the HTTP routes are in `app/api/routes/admin*.py`, their
dependencies in `app.api.admin_deps`, the pages' one layout in `app/api/templates/admin/`.
"""
