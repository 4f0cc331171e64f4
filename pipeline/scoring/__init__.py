"""The scorer: the paper's M1/M2/M3 (eq. 7-9), error vs distance, MOT metrics, reports.

(the tracks files are read by pipeline.io.tracks_jsonl.read_tracks)

ground_truth  ground-truth positions from an annotation file (keypoints or exact)
matching      when a reported track counts as tracking a person (the gate)
paper_metrics M1, M2, M3 per video, distance bins, detection range, average over videos
mot           MOTA, IDF1 (motmetrics) and HOTA (trackeval) with ground-plane matching
evaluate      one tracks file against one annotation file
report        Table-1 style Markdown and plots
"""
