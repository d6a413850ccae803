"""Animations of a run (gantrylab.plotting.animation)."""

import numpy as np
import pytest

from gantrylab.params import preset


def test_animate_csv(tmp_path):
    from PIL import Image

    from gantrylab.errors import OptionError
    from gantrylab.plotting.animation import animate_csv

    t = np.linspace(0.0, 2.0, 201)
    csv = tmp_path / "run.csv"
    np.savetxt(
        csv,
        np.column_stack([t, 0.1 * np.sin(7 * t), 0.05 * t, 0.06 * t]),
        delimiter=",",
        header="t [s],theta [rad],x [m],x_ref [m]",
        comments="",
    )
    files = animate_csv(csv, preset("paper"), fps=10, mp4=False)
    assert files == [tmp_path / "run.gif"]
    with Image.open(files[0]) as im:
        assert im.n_frames == 21
    bad = tmp_path / "bad.csv"
    bad.write_text("t [s],x [m]\n0,0\n1,1\n")
    with pytest.raises(OptionError, match="lacks the column 'theta \\[rad\\]'"):
        animate_csv(bad, preset("paper"))
