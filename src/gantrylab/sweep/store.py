"""Deprecated alias of :mod:`gantrylab.studies.sweep.store`."""

from gantrylab._moved import warn_moved

warn_moved(__name__, "gantrylab.studies.sweep.store")

from gantrylab.io import json_text  # noqa: E402,F401
from gantrylab.io import write_bytes as atomic_write_bytes  # noqa: E402,F401
from gantrylab.io import write_json as write_json_atomic  # noqa: E402,F401
from gantrylab.studies.sweep.store import *  # noqa: E402,F401,F403
from gantrylab.studies.sweep.store import folder_entries, read_manifest, remove_stale_temporaries, sha256_file  # noqa: E402,F401
