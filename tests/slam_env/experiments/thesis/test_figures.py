"""The thesis' figures: their numbers and file names (drawn in test_report)."""

from slam_env.experiments.thesis.figures import figure_file, figure_numbers


def test_each_figure_of_the_chapter_is_drawn_once_into_its_own_file():
    assert sorted(figure_numbers()) == [f"5.{n}" for n in range(1, 10)]
    assert figure_file("5.1") == "figure_5_1.png"
    assert len({figure_file(number) for number in figure_numbers()}) == 9
