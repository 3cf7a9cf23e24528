"""The applications built on the rooms below: the live window (view, view_panel), hot
reload (reload), batches on local workers or Dask (batch, batch_worker, batch_dask), the
benchmark (bench) and the pytest plugin (pytest_plugin).

Nothing in ssao imports from here but the command line (ssao.cli).
"""
