import pytest

from ifo_kit.__main__ import UsageError, _disc_options, build_parser
from ifo_kit.results import variant_of


def test_disc_options_are_cast_to_the_fields_types():
    options = _disc_options(["random_shift=4", "spectral_norm=true", "gradient_penalty=10",
                             "channels=8,16,16", "epochs_per_iteration=0.5",
                             "steps_per_iteration=7"])
    assert options == {"random_shift": 4, "spectral_norm": True, "gradient_penalty": 10.0,
                       "channels": (8, 16, 16), "epochs_per_iteration": 0.5,
                       "steps_per_iteration": 7}
    with pytest.raises(UsageError, match="KEY=VALUE"):
        _disc_options(["random_shift"])
    with pytest.raises(UsageError, match="random_shift"):
        _disc_options(["shift=4"])


def test_train_accepts_every_method_and_names_variants():
    from ifo_kit.methods import METHODS

    parser = build_parser()
    for method in METHODS:
        args = parser.parse_args(["train", "--env", "Hopper-v5", "--method", method,
                                  "--out", "x"])
        assert args.method == method
    config = {"disc": {"reward_form": "logit", "epochs_per_iteration": 1.0,
                       "random_shift": 4}, "render_substeps": 5}
    assert variant_of({"config": config}) == (
        "reward_form=logit;disc_epochs=1;random_shift=4;render_substeps=5")
    assert variant_of({"config": {"disc": {}, "render_substeps": 1}}) == ""
