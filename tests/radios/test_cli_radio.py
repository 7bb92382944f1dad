"""``cosim radio``: reference numbers, the two figures, and clear errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from cosim.cli import main

PNG = b"\x89PNG\r\n\x1a\n"


def test_cosim_radio_prints_numbers_and_writes_figures(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "radio"
    assert main(["radio", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    for number in ("0.090", "0.293", "0.637", "68.11", "105.38", "145.09"):
        assert number in text
    for name in ("fig1_outage.png", "fig2_index.png"):
        data = (out / name).read_bytes()
        assert data.startswith(PNG)
        assert len(data) > 10_000
    assert sorted(p.name for p in out.iterdir()) == ["fig1_outage.png", "fig2_index.png"]


def test_cosim_radio_flags_change_the_numbers(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["radio", "--out", str(tmp_path), "--r-min", "60", "75", "--j-scale", "100",
            "--zeta", "0.3", "--nu-p", "3", "--snr0", "1e7", "--r-x", "150", "--nu-s", "4",
            "--delta", "2", "--r0", "1"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    from radios import ChannelParams, r_star, r_x_from_zeta

    for r_min in (60.0, 75.0):
        assert f"{r_star(ChannelParams(r_min=r_min)):.2f}" in text
    assert f"{r_x_from_zeta(0.3, ChannelParams()):.2f}" in text
    assert "68.11" not in text  # only the requested r_min rows
    default = tmp_path / "default"
    assert main(["radio", "--out", str(default)]) == 0
    fig = (tmp_path / "fig2_index.png").read_bytes()
    assert fig.startswith(PNG) and len(fig) > 10_000
    assert fig != (default / "fig2_index.png").read_bytes()  # drawn for the requested curves


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["--delta", "-1"], "--delta"),
        (["--r-min", "50", "0"], "--r-min"),
        (["--snr0", "nan"], "--snr0"),
        (["--zeta", "60"], "--zeta"),
        (["--j-scale", "0"], "--j-scale"),
        (["--nu-p", "-3"], "--nu-p"),
        (["--r-x", "0"], "--r-x"),
    ],
)
def test_cosim_radio_bad_value_is_a_clear_error(
    argv: list[str], name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "never"
    code = main(["radio", "--out", str(out), *argv])
    assert code == 2
    err = capsys.readouterr().err
    assert name in err
    assert argv[-1] in err  # the offending value
    assert not out.exists()  # nothing written


def test_cosim_radio_non_numeric_flag_is_rejected_by_the_parser(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["radio", "--nu-s", "four"]) == 2
    err = capsys.readouterr().err
    assert "--nu-s" in err and "four" in err and err.count("\n") == 1  # one line, no usage block


def test_cosim_radio_unwritable_out_is_an_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    assert main(["radio", "--out", str(blocker / "sub")]) == 1
    assert "--out" in capsys.readouterr().err
