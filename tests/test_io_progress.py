"""The commands' progress callbacks: a line every ~2 % on stdout where stderr is not a terminal (stderr
keeps only an error's one line)."""

from satsplat_addon.io.progress import cli_progress, log_lines


def test_without_a_terminal_a_line_about_every_two_percent_and_the_last(capsys):
    report = cli_progress("sfm")  # pytest's captured stderr is no terminal
    for done in range(1, 201):
        report(done, 200)
    cap = capsys.readouterr()
    lines = cap.out.splitlines()
    assert cap.err == ""
    # a line at 1, then each time 200 // 50 = 4 more are done, and at the end
    assert lines == [f"sfm: {d}/200" for d in [*range(1, 200, 4), 200]]


def test_a_repeated_or_small_total_still_ends_with_the_last(capsys):
    report = log_lines("synth scene")
    for done in (1, 1, 2, 3):
        report(done, 3)
    assert capsys.readouterr().out.splitlines() == ["synth scene: 1/3", "synth scene: 2/3", "synth scene: 3/3"]
