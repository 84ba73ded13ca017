"""Helpers with no robot or learning content: the config mechanism (config), the device check (devices), atomic file
writes (atomic_io), provenance (git revision, device name), argparse value types (cli_args), Warp's module log
(warp_log). Imports nothing from the rest of warp_quad."""
