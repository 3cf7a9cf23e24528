"""The `ssao` command line (installed as the package ssao.cli)."""
