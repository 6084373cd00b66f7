"""Bad input anywhere gives a specific error: InputError in the library, one line and exit 2 in the CLI."""

import numpy as np
import pytest
from click.testing import CliRunner

import selaxis as sx
from selaxis.cli import main

EL = sx.Element.default()


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: sx.rotation_matrix((0.0, 1.0), 0.3), "axis must have shape"),
        (lambda: sx.rotation_matrix((0.0, 0.0, 2.0), 0.3), "unit vectors"),
        (lambda: sx.rotation_matrix((0.0, 0.0, 1.0), np.nan), "finite"),
        (lambda: sx.rotation_matrix(np.eye(3), np.ones(2)), "broadcast"),
        (lambda: sx.twist_exp((0.0, 0.0, 1.0), 0.3), "xi must have shape"),
        (lambda: sx.twist_exp((0, 0, 0, 0, 0, np.nan), 0.3), "finite"),
        (lambda: sx.forward_statics(EL, (1, 0, 3), (4.0, 0.0), tol="a"), "tol"),
        (lambda: sx.forward_statics(EL, (1, 0, 3), (4.0, 0.0), max_iter=1.5), "max_iter"),
        (lambda: sx.forward_statics(EL, (1, 0, 3), (4.0, 0.0), max_iter=0), "max_iter"),
        (lambda: sx.forward_statics(EL, (1, 0, 3), np.array([True, False])), "booleans"),
        (lambda: sx.inverse_statics(EL, (1, 0, 3), (0.1, 0, 0), theta_tol="a"), "theta_tol"),
        (lambda: sx.inverse_statics(EL, (1, 0, 3), (0.1, 0, 0), force_max=None), "force_max"),
        (lambda: sx.axes_from_melted(EL, [(1.5, 2.7)]), "whole numbers"),
        (lambda: sx.axes_from_melted(EL, [(True, 3)]), "whole numbers"),
        (lambda: sx.axes_from_melted(EL, 5), "list of"),
        (lambda: sx.sweep_workspace(EL, "successive", samples_per_step=10, seed=-1), "seed"),
        (lambda: sx.sweep_workspace(EL, "successive", samples_per_step=10, seed="a"), "seed"),
        (lambda: sx.plan(EL, (30.0, 0.0, 10.0), seed=-1), "seed"),
        (lambda: sx.workspace_figure([]), "non-empty"),
        (lambda: sx.plot_workspace("x"), "WorkspaceResult"),
        (lambda: sx.plot_configuration(EL, (1, 0, 3), (0.1, 0.0, 0.2), view=(1.0,)), "view"),
        (lambda: sx.Element.from_toml(None), "file name"),
    ],
)
def test_library_errors(call, match):
    with pytest.raises(sx.InputError, match=match):
        call()


@pytest.mark.parametrize(
    ("call", "name"),
    [
        (lambda: sx.forward_statics(EL, (1, 0, 3), None), "forces"),
        (lambda: sx.forward_kinematics(EL, (1, 0, 3), None), "theta"),
        (lambda: sx.inverse_statics(EL, (1, 0, 3), None), "theta"),
        (lambda: sx.FrozenShape(None, None), "frozen rotations"),
        (lambda: sx.FrozenShape(np.eye(3)[None], None), "frozen bend"),
        (lambda: sx.MeltState(EL).step((3, 0, 0), None), "forces"),
    ],
)
def test_none_where_an_array_is_expected_is_named(call, name):
    # (the shared validator; NumPy would read None as NaN, or fail deep inside on an object array)
    with pytest.raises(sx.InputError, match=f"^{name} must be an array of numbers, got None$"):
        call()


def test_none_inside_an_array_is_named_and_gravity_none_stays_weightless():
    with pytest.raises(sx.InputError, match=r"^forces must be an array of numbers, got \[4\.0, None\]$"):
        sx.forward_statics(EL, (1, 0, 3), [4.0, None])
    weightless = sx.forward_statics(EL, (1, 0, 3), (4.0, 0.0), gravity=None)
    np.testing.assert_array_equal(weightless.theta, sx.forward_statics(EL, (1, 0, 3), (4.0, 0.0)).theta)


def test_absurd_forces_raise_instead_of_returning_nan():
    # Refused at the boundary, naming the argument, before the energies could overflow.
    with pytest.raises(sx.InputError, match="forces must be at most"):
        sx.forward_statics(EL, (1, 0, 3), (1e308, 1e308))


def test_balanced_co_contraction_buckles_to_a_stable_shape():
    # Equal large tensions on transverse joints: theta = 0 balances but is a maximum of V.
    eq = sx.forward_statics(EL, (3, 3, 3), (10.0, 10.0))
    assert eq.stable and eq.converged and np.all(np.abs(eq.theta) > 1.0)
    # Small equal tensions leave the flat strip a true minimum.
    eq = sx.forward_statics(EL, (3, 3, 3), (3.0, 3.0))
    np.testing.assert_array_equal(eq.theta, 0.0)
    assert eq.stable


def _bad_file(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_files(tmp_path):
    seq = _bad_file(tmp_path, "s.toml", "[[step]]\nmelt = [[1.9, 2.7]]\nforces = [4.0, 0.0]\n")
    with pytest.raises(sx.ElementFileError, match="whole numbers"):
        sx.run_sequence(EL, sx.io.read_sequence(seq).steps)
    el = _bad_file(tmp_path, "e.toml", "tendon = 5\n")
    with pytest.raises(sx.ElementFileError, match="array of tables"):
        sx.Element.from_toml(el)


def _cli(*args):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize(
    "args",
    [
        ("plot", "--axes", "1,0,3", "--forces", "4,0", "-o", "/proc/selaxis-test/x.png"),
        ("angle-force", "--axes", "1,0,3", "-o", "/proc/selaxis-test/x.png"),
        ("workspace", "-o", "/proc/selaxis-test/w.png"),
        ("workspace", "-o", "w.xyz"),
        ("workspace", "--mode", "successive", "--samples", "10", "--seed", "-1"),
        ("plan", "--target", "30,0,10", "--steps", "2", "--seed", "-1"),
        ("sequence", "BATCH"),
        ("forward", "--axes", "1,0,3", "--forces", "4,0", "--element", "ELEMENT"),
    ],
)
def test_cli_errors_are_one_line(tmp_path, args):
    files = {
        "BATCH": _bad_file(
            tmp_path, "b.toml", "[[step]]\naxes = [[3,0,0],[1,0,0]]\nforces = [[4,0],[4,0]]\n"
        ),
        "ELEMENT": _bad_file(tmp_path, "e.toml", "tendon = 5\n"),
    }
    r = _cli(*(files.get(a, a) for a in args))
    assert r.exit_code == 2, r.output
    assert "Traceback" not in r.output
    assert len([line for line in r.output.splitlines() if line.strip()]) == 1
    assert r.output.startswith("selaxis: error:")
