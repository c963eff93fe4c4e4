"""aec.SparseCoder: equal to the Rust coder bit for bit, every input layout, typed errors."""

import pickle

import numpy as np
import pytest

import aec

N, P, L = 256, 225, 10


def read(directory, name, dtype, shape=None):
    values = np.fromfile(directory / name, dtype=np.dtype(dtype).newbyteorder("<"))
    return values if shape is None else values.reshape(shape)


def test_the_binding_equals_the_rust_coder_bit_for_bit(reference_steps):
    coder = aec.SparseCoder(n_atoms=600, patch_dim=N, atoms_per_patch=L, learning_rate=0.5, seed=3)
    atoms = read(reference_steps, "dictionary0.f32", np.float32, (600, N)).T
    assert np.array_equal(coder.dictionary, atoms)
    for k in range(3):
        # Rust writes the batch column-major: as (P, N) rows it is x.T.
        x = read(reference_steps, f"x{k}.f32", np.float32, (P, N)).T
        code = coder.encode_and_learn(np.ascontiguousarray(x))
        assert np.array_equal(code["indices"], read(reference_steps, f"indices{k}.i64", np.int64, (P, L)))
        assert np.array_equal(code["coefficients"], read(reference_steps, f"coefficients{k}.f32", np.float32, (P, L)))
        assert np.array_equal(code["residual"], read(reference_steps, f"residual{k}.f32", np.float32, (P, N)).T)
        assert np.float32(code["error"]) == read(reference_steps, f"error{k}.f32", np.float32)[0]
    after = read(reference_steps, "dictionary3.f32", np.float32, (600, N)).T
    assert np.array_equal(coder.dictionary, after)


def patches(rng, n=N, p=P):
    x = rng.standard_normal((n, p)).astype(np.float32)
    return x / np.linalg.norm(x, axis=0)


@pytest.mark.parametrize("layout", ["C", "F", "strided"])
def test_every_memory_layout_gives_the_same_code(layout):
    x = patches(np.random.default_rng(0))
    reference = aec.SparseCoder(seed=1).encode(np.asfortranarray(x))
    if layout == "C":
        given = np.ascontiguousarray(x)
    elif layout == "F":
        given = np.asfortranarray(x)
    else:
        wide = np.zeros((N, 2 * P), dtype=np.float32)
        wide[:, ::2] = x
        given = wide[:, ::2]
        assert not given.flags.c_contiguous and not given.flags.f_contiguous
    code = aec.SparseCoder(seed=1).encode(given)
    for key in ("indices", "coefficients", "residual"):
        assert np.array_equal(code[key], reference[key]), key
    assert code["error"] == reference["error"]


def test_matching_pursuit_never_increases_the_residual():
    coder = aec.SparseCoder(n_atoms=100, patch_dim=64, atoms_per_patch=1, init="white_noise", seed=4)
    x = patches(np.random.default_rng(5), 64, 30)
    previous = np.ones(30, dtype=np.float32)
    for atoms_per_patch in range(1, 8):
        coder = aec.SparseCoder(n_atoms=100, patch_dim=64, atoms_per_patch=atoms_per_patch, init="white_noise", seed=4)
        residual = np.linalg.norm(coder.encode(x)["residual"], axis=0)
        assert np.all(residual <= previous + 1e-6)
        previous = residual


@pytest.mark.parametrize(
    "x, message",
    [
        (np.zeros((N, 4), dtype=np.float64), "float32"),
        (np.zeros((64, 4), dtype=np.float32), "patch dimension 256"),
        (np.zeros(N, dtype=np.float32), "2"),
        ([[0.0] * 4] * N, "NumPy float32 array"),
        (np.zeros((N, 0), dtype=np.float32), "no patches"),
        (np.full((N, 2), np.nan, dtype=np.float32), "finite"),
    ],
)
def test_bad_input_is_a_value_error_that_names_the_problem(x, message):
    with pytest.raises(ValueError, match=message):
        aec.SparseCoder(seed=0).encode(x)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(atoms_per_patch=0), "atoms_per_patch|atoms per patch"),
        (dict(learning_rate=-1.0), "learning"),
        (dict(patch_dim=100), "Gabor sub-fields"),
        (dict(init="pink"), "not 'gabor'"),
        (dict(init=np.zeros((3, 3), dtype=np.float32)), "shape"),
    ],
)
def test_bad_parameters_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        aec.SparseCoder(**kwargs)


def test_the_dictionary_is_a_live_read_only_view():
    coder = aec.SparseCoder(seed=2)
    view = coder.dictionary
    assert view.shape == (N, 600) and view.dtype == np.float32
    assert not view.flags.writeable
    with pytest.raises(ValueError):
        view[0, 0] = 1.0
    before = view.copy()
    coder.encode_and_learn(patches(np.random.default_rng(1)))
    assert not np.array_equal(view, before), "the view shows the learned atoms"
    np.testing.assert_allclose(np.linalg.norm(view, axis=0), 1.0, rtol=1e-5)
    del coder
    assert np.isfinite(view).all(), "the view keeps the coder alive"


def test_learning_reduces_the_error_on_sparse_data():
    rng = np.random.default_rng(7)
    hidden = rng.standard_normal((64, 40)).astype(np.float32)
    hidden /= np.linalg.norm(hidden, axis=0)

    def batch(p=100):
        coefs = np.zeros((40, p), dtype=np.float32)
        for j in range(p):
            coefs[rng.choice(40, 2, replace=False), j] = rng.standard_normal(2)
        return (hidden @ coefs).astype(np.float32)

    coder = aec.SparseCoder(n_atoms=40, patch_dim=64, atoms_per_patch=2, learning_rate=0.5, init="white_noise", seed=3)
    test = batch(400)
    before = coder.encode(test)["error"]
    for _ in range(300):
        coder.encode_and_learn(batch())
    after = coder.encode(test)["error"]
    assert after < 0.5 * before, (before, after)


def test_pickle_and_save_continue_bit_for_bit(tmp_path):
    rng = np.random.default_rng(9)
    coder = aec.SparseCoder(seed=5)
    coder.encode_and_learn(patches(rng))
    copy = pickle.loads(pickle.dumps(coder))
    coder.save(tmp_path / "coder.ckpt")
    loaded = aec.SparseCoder.load(tmp_path / "coder.ckpt")
    x = patches(rng)
    expected = coder.encode_and_learn(x)
    for other in (copy, loaded):
        code = other.encode_and_learn(x)
        assert np.array_equal(code["residual"], expected["residual"])
        assert np.array_equal(other.dictionary, coder.dictionary)


def test_a_damaged_file_is_a_value_error_naming_it(tmp_path):
    path = tmp_path / "coder.ckpt"
    aec.SparseCoder(n_atoms=10, patch_dim=64, init="white_noise").save(path)
    data = bytearray(path.read_bytes())
    data[-1] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="coder.ckpt.*checksum"):
        aec.SparseCoder.load(path)
    with pytest.raises(ValueError, match="not an AEC checkpoint"):
        aec.SparseCoder.from_bytes(b"not a checkpoint at all, just bytes")


def test_features_are_the_mean_squared_coefficients():
    coder = aec.SparseCoder(seed=1)
    code = coder.encode(patches(np.random.default_rng(2)))
    expected = np.zeros(600, dtype=np.float64)
    for j in range(P):
        for atom, coef in zip(code["indices"][j], code["coefficients"][j]):
            if atom >= 0:
                expected[atom] += float(coef) ** 2
    np.testing.assert_allclose(coder.features(), expected / P, rtol=1e-5, atol=1e-9)


def _with_checksum(header_and_payload):
    """Bytes whose header states the payload's true length and CRC-32 (a crafted file)."""
    import struct
    import zlib

    data = bytearray(header_and_payload)
    payload = bytes(data[24:])
    data[12:20] = struct.pack("<Q", len(payload))
    data[20:24] = struct.pack("<I", zlib.crc32(payload))
    return bytes(data)


def test_hostile_bytes_are_value_errors_in_bounded_memory():
    import resource
    import struct

    good = aec.SparseCoder(n_atoms=10, patch_dim=64, init="white_noise").to_bytes()
    rng = np.random.default_rng(11)
    cases = [
        (b"", "not an AEC checkpoint"),
        (good[:10], "not an AEC checkpoint"),
        (good[: len(good) // 2], "truncated"),
        (rng.integers(0, 256, 4096, dtype=np.uint8).tobytes(), "not an AEC checkpoint"),
        (good[:24] + rng.integers(0, 256, len(good) - 24, dtype=np.uint8).tobytes(), "checksum"),
        # The header claims 2^62 payload bytes: refused by the file's length, nothing allocated.
        (good[:12] + struct.pack("<Q", 1 << 62) + good[20:], "truncated"),
        # A valid header and checksum around a payload that declares a huge length first.
        (_with_checksum(good[:24] + b"\xfd" + struct.pack("<Q", 1 << 60) + good[24:]), "decode"),
        # A payload cut short, with a header that matches it.
        (_with_checksum(good[: len(good) - 100]), "decode"),
    ]
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for data, message in cases:
        with pytest.raises(ValueError, match=message):
            aec.SparseCoder.from_bytes(data)
    grown_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before
    assert grown_kib < 256 * 1024, f"from_bytes grew the process by {grown_kib} KiB"
    with pytest.raises(TypeError):
        aec.SparseCoder.from_bytes("a string is not bytes")
