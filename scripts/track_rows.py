"""Markdown rows of scripts/track-tables.sh from occwm's JSON on stdin.

  track_rows.py stats TRACK          (occwm stats --json)
  track_rows.py eval TRACK REGION    (occwm eval --baseline ... --json)
"""
import json
import sys


def pct(v):
    return "-" if v is None else f"{100 * v:.2f}"


def stats_row(track, d):
    o, dr = d.get("observation"), d.get("odometry_drift")
    if o is None:
        obs = ["100 / 100 (the ground truth)", "-", pct(1 - d["unknown_fraction"])]
    else:
        obs = [f"{pct(o['iou'])} / {pct(o['miou'])}",
               f"{pct(o['iou_in_view'])} / {pct(o['miou_in_view'])}",
               pct(o["known_fraction"])]
    if dr is None:
        drift = ["-", "-"]
    else:
        drift = [f"{dr['per_frame_translation_m']:.4f} / {dr['per_frame_rotation_deg']:.3f}",
                 f"{dr['over_16_frames_translation_m']:.4f} / "
                 f"{dr['over_16_frames_rotation_deg']:.3f}"]
    return f"| {track} | " + " | ".join(obs + drift) + " |"


def eval_row(track, region, d):
    def cell(r):
        text = f"{r['iou']:.2f} / {r['miou']:.2f}"
        person = r["per_class_iou"].get("person")
        return text if person is None else f"{text} (person {person:.2f})"
    cells = " | ".join(cell(r) for r in d["results"])
    return f"| {track} | {region} | {cells} |"


def main(argv):
    d = json.load(sys.stdin)
    if argv[1] == "stats":
        print(stats_row(argv[2], d))
    else:
        print(eval_row(argv[2], argv[3], d))


if __name__ == "__main__":
    main(sys.argv)
