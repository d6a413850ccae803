"""Atomic output files (gantrylab.io)."""


def test_atomic_output_has_the_usual_mode(tmp_path):
    """Outputs get the mode open() would give (mkstemp's 0600 is not kept)."""
    import os
    import stat

    from gantrylab.io import FILE_MODE, write_text

    p = write_text(tmp_path / "a.txt", "x")
    assert stat.S_IMODE(os.stat(p).st_mode) == FILE_MODE == 0o666 & ~_umask()


def _umask():
    import os

    m = os.umask(0)
    os.umask(m)
    return m
