"""bench/quality_table.py pairs two runs' numbers only where both evals scored the same clips."""


def models(n_clips: int, pixel_voc: float, ranking_voc: float) -> dict:
    return {"ranking": {"voc": ranking_voc, "n_clips": n_clips}, "pixel": {"voc": pixel_voc, "n_clips": n_clips}}


def test_same_clips_needs_equal_counts_and_equal_pixel_scores(quality_table):
    a = models(28, 0.73, 0.9)
    assert quality_table.same_clips(a, models(28, 0.73, 0.5), "voc")  # another model, same clips
    # The test splits of two training shards can hold as many clips; the pixel baseline tells them apart.
    assert not quality_table.same_clips(a, models(28, 0.61, 0.9), "voc")
    assert not quality_table.same_clips(a, models(27, 0.73, 0.9), "voc")
