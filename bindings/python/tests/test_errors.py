"""Bad input raises the right exception with the library's message; misuse never crashes."""

import ctypes

import numpy as np
import pytest

import aero
from aero import _abi, _lib, errors

from conftest import SMALL, car_heights, requires


def test_every_status_has_an_exception_and_a_name():
    codes = [v for k, v in vars(_abi).items() if k.startswith("AERO_ERROR_")]
    assert sorted(codes) == list(range(1, 13))
    for code in codes:
        exc = errors.for_status(code, "detail")
        assert isinstance(exc, aero.AeroError) and exc.status == code
        assert type(exc) is not aero.AeroError
        assert aero.status_string(code)
    unknown = errors.for_status(999, "x")
    assert type(unknown) is aero.AeroError and unknown.status == 999


@requires("aero_model_preset")
def test_unknown_preset_is_invalid_argument():
    with pytest.raises(aero.InvalidArgumentError) as info:
        aero.Model.preset("no-such-car", 32)
    assert info.value.status == _abi.AERO_ERROR_INVALID_ARGUMENT
    assert "no-such-car" in str(info.value)
    assert aero.last_error() == str(info.value)


@requires("aero_model_preset", "aero_model_load")
def test_strings_with_a_nul_character_are_refused(scratch):
    # C would read "f1\0x" as "f1".
    with pytest.raises(aero.InvalidArgumentError, match="NUL character at offset 2"):
        aero.Model.preset("f1\0x", 32)
    with pytest.raises(aero.InvalidArgumentError, match="NUL"):
        aero.Model.load(str(scratch / "car.png") + "\0.obj")


@requires("aero_model_load")
def test_missing_file_is_io_error(scratch):
    with pytest.raises(aero.AeroIOError) as info:
        aero.Model.load(scratch / "missing.png")
    assert "missing.png" in str(info.value)
    assert isinstance(info.value, OSError)


@requires("aero_model_load")
def test_corrupt_file_is_format_error(scratch):
    path = scratch / "broken.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n-- not really a png --")
    with pytest.raises(aero.FormatError):
        aero.Model.load(path, 0.05)


def test_bad_tunnel_values(f1):
    with pytest.raises(aero.InvalidArgumentError, match="air_speed_mph"):
        aero.Tunnel(f1, air_speed_mph=500)
    with pytest.raises(aero.InvalidArgumentError, match="restitution"):
        aero.Tunnel(f1, restitution=float("nan"))
    with pytest.raises(aero.InvalidArgumentError, match="particles"):
        aero.Tunnel(f1, particles=-1)
    with pytest.raises(aero.InvalidArgumentError, match="surface"):
        aero.Tunnel(f1, surface="glass")
    with pytest.raises(TypeError, match="unknown field"):
        aero.Tunnel(f1, wind="strong")
    with pytest.raises(TypeError, match="unknown field"):
        aero.Tunnel(f1, internal_cookie=1)
    with pytest.raises(aero.InvalidArgumentError):
        aero.Tunnel(f1, surface=7)  # a bad enum value from C is an error, not UB


def test_definition_without_cookie_is_uninitialised(f1):
    blank = _abi.AeroTunnelDef()
    out = ctypes.c_void_p()
    status = _lib.raw("aero_tunnel_new")(f1, ctypes.byref(blank), ctypes.byref(out))
    assert status == _abi.AERO_ERROR_UNINITIALIZED
    with pytest.raises(aero.UninitializedError):
        _lib.check(status)
    assert not out.value  # out-parameters are written only on success


def test_wrong_arrays(f1):
    with aero.Tunnel(f1, **SMALL) as tunnel:
        with pytest.raises(aero.InvalidArgumentError, match="shape"):
            tunnel.set_heights(np.zeros((3, 3)))
        with pytest.raises(TypeError, match="dtype"):
            tunnel.set_heights(np.zeros(f1.shape, dtype=np.complex64))
        with pytest.raises(TypeError, match="dtype"):
            tunnel.set_heights(np.full(f1.shape, "a"))
        bad = f1.heights()
        bad[0, 0] = -1
        with pytest.raises(aero.InvalidArgumentError, match="height"):
            tunnel.set_heights(bad)
        # The tunnel still works after rejected input.
        assert tunnel.run().drag_force > 0
    with pytest.raises(aero.InvalidArgumentError):
        aero.Model.from_heights(np.zeros(5), 0.1)
    with pytest.raises(aero.InvalidArgumentError):
        aero.Model.from_heights(np.ones((4, 4)), 0.0)
    with pytest.raises(aero.InvalidArgumentError):
        aero.Model.from_heights(np.full((4, 4), np.nan), 0.1)


def test_closed_handles_raise_instead_of_crashing(f1):
    model = aero.Model.from_heights(*car_heights())
    tunnel = aero.Tunnel(model, **SMALL)
    model.close()
    model.close()  # idempotent
    with pytest.raises(aero.ClosedError):
        model.heights()
    with pytest.raises(aero.ClosedError):
        aero.Tunnel(model)
    # The tunnel owns its own copy of the heights: still usable after the model is closed.
    assert tunnel.run().drag_force > 0
    tunnel.close()
    for call in (tunnel.run, tunnel.metrics, tunnel.heatmap, tunnel.particles, lambda: tunnel.step(1)):
        with pytest.raises(aero.ClosedError):
            call()
    with pytest.raises(aero.ClosedError):
        with tunnel:
            pass
    with pytest.raises(TypeError):
        aero.Tunnel("f1")


def test_null_pointers_are_reported():
    status = _lib.raw("aero_tunnel_run")(None)
    assert status == _abi.AERO_ERROR_NULL_POINTER
    assert aero.last_error()
    _lib.raw("aero_model_free")(None)  # free(NULL) is a no-op


@requires("aero_model_generate")
def test_generated_cars_come_from_their_seed_and_refuse_bad_input():
    van = aero.Model.generate(17, "van", nx=32)
    assert van.nx == 32 and van.ny > 2
    again = aero.Model.generate(17, "van", nx=32)
    np.testing.assert_array_equal(van.heights(), again.heights())
    other = aero.Model.generate(18, "van", nx=32)
    assert not np.array_equal(van.heights(), other.heights())
    # Any kind: some car from the seed, at the given resolution.
    assert aero.Model.generate(2**64 - 1, nx=16).nx == 16
    with pytest.raises(aero.InvalidArgumentError, match="sports-car"):
        aero.Model.generate(17, "boat")
    with pytest.raises(aero.InvalidArgumentError, match="nx"):
        aero.Model.generate(17, "van", nx=8)
    for seed in (-1, 2**64, 1.5, True):
        with pytest.raises(aero.InvalidArgumentError, match="seed"):
            aero.Model.generate(seed)
    with pytest.raises(TypeError):
        aero.Model.generate(17, kind=3)
