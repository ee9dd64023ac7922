"""Live mode: cameras' streams tracked as they arrive, an incremental estimator over the finished network, a live
page, and on stop the same artifacts as a batch run plus a comparison with one (``stereotrack live``)."""
