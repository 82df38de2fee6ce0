"""save_goal_model / load_goal_model, and goal models built from the goal_space configs."""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import pytest
import torch
import yaml

from agrl.modules import (
    VQVAE,
    GaussianVAE,
    IdentityGoalModel,
    VAELoss,
    VQVAELoss,
    build_goal_model,
    fit_goal_model,
    load_goal_model,
    save_goal_model,
)
from agrl.modules.goals import io as goal_model_io

CONF = Path(__file__).resolve().parents[2] / "agrl" / "conf" / "goal_space"
GOALS = torch.rand(200, 2, generator=torch.Generator().manual_seed(0)) * 600


def trained(kind):
    torch.manual_seed(0)
    settings = {"epochs": 2, "batch_size": 64, "lr": 1e-3}
    if kind == "vae":
        model = GaussianVAE(2, latent_dim=2, hidden_sizes=[16, 8])
        fit_goal_model(model, VAELoss(model), GOALS, **settings)
    elif kind == "vqvae":
        model = VQVAE(2, num_codes=6, embedding_dim=3, hidden_sizes=[16])
        fit_goal_model(model, VQVAELoss(model), GOALS, **settings)
    else:
        model = IdentityGoalModel(2, log_var=-0.5)
        fit_goal_model(model, None, GOALS, epochs=0)
    return model


@pytest.mark.parametrize("kind", ["vae", "vqvae", "joint"])
def test_round_trip_gives_identical_outputs(kind, tmp_path):
    model = trained(kind)
    path = save_goal_model(model, tmp_path / "run" / "goal_model.pt")
    again = load_goal_model(path)
    assert type(again) is type(model) and again.config == model.config
    for name, value in model.state_dict().items():
        assert torch.equal(again.state_dict()[name], value), name
    code = model.sample_prior(16, torch.Generator().manual_seed(5))
    assert torch.equal(again.sample_prior(16, torch.Generator().manual_seed(5)), code)
    assert torch.equal(again.encode(GOALS), model.encode(GOALS))
    for a, b in zip(again.decode(code), model.decode(code), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(again.log_prob(GOALS[:16], code), model.log_prob(GOALS[:16], code))


def test_file_holds_only_weights_only_data(tmp_path):
    path = save_goal_model(trained("vae"), tmp_path / "goal_model.pt")
    payload = torch.load(path, weights_only=True)
    assert payload["kind"] == "vae"
    assert payload["config"]["hidden_sizes"] == [16, 8]
    assert "normalizer.loc" in payload["state_dict"]
    assert len(payload["sha256"]) == 64 and int(payload["sha256"], 16) >= 0


def test_save_is_atomic_and_overwrites(tmp_path):
    path = tmp_path / "goal_model.pt"
    save_goal_model(trained("vae"), path)
    save_goal_model(trained("joint"), path)
    assert isinstance(load_goal_model(path), IdentityGoalModel)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goal_model.pt"]  # no temp left


def test_failed_save_leaves_previous_file_and_no_temp(tmp_path, monkeypatch):
    path = tmp_path / "goal_model.pt"
    save_goal_model(trained("vae"), path)
    before = path.read_bytes()

    def broken_save(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_goal_model(trained("vqvae"), path)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["goal_model.pt"]


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="no goal model file"):
        load_goal_model(tmp_path / "nope.pt")


@pytest.mark.parametrize(
    ("write", "message"),
    [
        (lambda p: p.write_bytes(b"not a zip archive"), "is not a readable goal model file"),
        (lambda p: torch.save({"weights": torch.zeros(3)}, p), "is not an agrl goal model file"),
        (lambda p: torch.save(torch.zeros(3), p), "is not an agrl goal model file"),
        (lambda p: p.write_bytes(pickle.dumps(object())), "is not a readable goal model file"),
    ],
)
@pytest.mark.filterwarnings("ignore:Detected pickle protocol")  # torch, on the foreign pickle
def test_corrupt_or_foreign_file_names_the_path(tmp_path, write, message):
    path = tmp_path / "goal_model.pt"
    write(path)
    with pytest.raises(ValueError, match=message) as info:
        load_goal_model(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.99])
def test_truncated_file_names_the_path(tmp_path, keep):
    path = save_goal_model(trained("vae"), tmp_path / "goal_model.pt")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(ValueError, match="not a readable goal model file") as info:
        load_goal_model(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def _flip_weight_byte(path: Path, model) -> None:
    """Changes one byte inside the stored bytes of ``model``'s largest tensor."""
    state = model.state_dict()
    name = max(state, key=lambda key: state[key].numel())
    data = bytearray(path.read_bytes())
    at = data.find(state[name].contiguous().numpy().tobytes())
    assert at > 0, name
    data[at + 5] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("kind", ["vae", "vqvae"])
def test_changed_weight_byte_is_a_checksum_error(tmp_path, kind):
    model = trained(kind)
    path = save_goal_model(model, tmp_path / "goal_model.pt")
    size = path.stat().st_size
    _flip_weight_byte(path, model)
    assert path.stat().st_size == size
    # torch itself reads the damaged weight without complaint ...
    assert torch.load(path, weights_only=True)["kind"] == kind
    # ... the checksum does not.
    message = f"{path}: contents differ from the SHA-256 recorded at save time"
    with pytest.raises(ValueError, match=f"^{re.escape(message)}") as info:
        load_goal_model(path)
    assert "\n" not in str(info.value)


def test_edited_contents_without_a_new_checksum_are_refused(tmp_path):
    path = save_goal_model(trained("vae"), tmp_path / "goal_model.pt")
    payload = torch.load(path, weights_only=True)
    payload["state_dict"]["normalizer.scale"] *= 2
    torch.save(payload, path)
    with pytest.raises(ValueError, match="differ from the SHA-256"):
        load_goal_model(path)


@pytest.mark.parametrize("kind", ["vae", "vqvae", "joint"])
def test_files_without_a_checksum_still_load(tmp_path, kind):
    model = trained(kind)
    path = save_goal_model(model, tmp_path / "goal_model.pt")
    payload = torch.load(path, weights_only=True)
    del payload["sha256"]  # as written before files carried one
    torch.save(payload, path)
    with pytest.warns(UserWarning, match="saved without a checksum"):
        again = load_goal_model(path)
    for name, value in model.state_dict().items():
        assert torch.equal(again.state_dict()[name], value), name


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda p: p.update(kind="gan"), "unknown goal-model kind 'gan'"),
        (lambda p: p.update(version=99), "format version 99"),
        (lambda p: p["config"].update(hidden_sizes=[4]), "does not rebuild"),
        (lambda p: p["config"].update(dropout=0.1), "unknown vae model option"),
    ],
)
def test_mismatched_contents_are_reported(tmp_path, edit, message):
    path = save_goal_model(trained("vae"), tmp_path / "goal_model.pt")
    payload = torch.load(path, weights_only=True)
    edit(payload)
    payload["sha256"] = goal_model_io._content_sha256(payload)  # consistent, but wrong
    torch.save(payload, path)
    with pytest.raises(ValueError, match=message) as info:
        load_goal_model(path)
    assert str(path) in str(info.value)


def test_only_goal_models_are_saved(tmp_path):
    with pytest.raises(ValueError, match="can only save the goal models"):
        save_goal_model(torch.nn.Linear(2, 2), tmp_path / "x.pt")


@pytest.mark.parametrize(
    ("name", "cls", "loss_cls"),
    [
        ("vae", GaussianVAE, VAELoss),
        ("vqvae", VQVAE, VQVAELoss),
        ("joint", IdentityGoalModel, None),
    ],
)
def test_configs_build_their_models(name, cls, loss_cls):
    cfg = yaml.safe_load((CONF / f"{name}.yaml").read_text())
    assert cfg["kind"] == name
    model, loss = build_goal_model(cfg, goal_dim=2)
    assert type(model) is cls
    assert (loss is None) if loss_cls is None else type(loss) is loss_cls
    # Every model option in the file reaches the model (nothing silently ignored).
    for key, value in cfg["model"].items():
        assert model.config[key] == value, key
    for key, value in (cfg.get("loss") or {}).items():
        assert getattr(loss, key) == value, key
    quick = cfg["train"] | {"epochs": min(cfg["train"]["epochs"], 1)}
    fit_goal_model(model, loss, GOALS, **quick)


def test_config_defaults_are_the_papers_dots_settings():
    vae = yaml.safe_load((CONF / "vae.yaml").read_text())
    assert vae["model"]["latent_dim"] == 2 and vae["model"]["hidden_sizes"] == [64, 64]
    assert vae["model"]["decoder_log_var_clamp"] == [-2.0, 2.0]
    assert vae["loss"]["beta"] == 10.0
    assert vae["train"] == {"epochs": 1000, "batch_size": 1024, "lr": 1e-4}
    vq = yaml.safe_load((CONF / "vqvae.yaml").read_text())
    assert (vq["model"]["num_codes"], vq["model"]["embedding_dim"]) == (10, 8)
    assert vq["loss"]["commitment"] == 0.25
    assert (vq["train"]["epochs"], vq["train"]["lr"]) == (700, 3e-4)


@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ({"kind": "flow"}, "unknown goal-model kind 'flow'"),
        ({"kind": "vae", "model": {"latent": 2}}, r"unknown vae model option\(s\) \['latent'\]"),
        ({"kind": "vae", "loss": {"kl_weight": 1}}, r"unknown vae loss option\(s\)"),
        ({"kind": "joint", "loss": {"beta": 1.0}}, "has no loss"),
    ],
)
def test_bad_configs_are_clear_errors(cfg, message):
    with pytest.raises(ValueError, match=message):
        build_goal_model(cfg, goal_dim=2)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_load_onto_cuda(tmp_path):
    model = trained("vae")
    again = load_goal_model(save_goal_model(model, tmp_path / "m.pt"), device="cuda")
    code = torch.zeros(3, 2)
    assert torch.allclose(again.decode(code.cuda())[0].cpu(), model.decode(code)[0], atol=1e-5)
