"""Markdown rows of scripts/track-tables.sh from occwm's JSON on stdin.

  track_rows.py stats TRACK          (occwm stats --json)
  track_rows.py eval TRACK REGION    (occwm eval --baseline ... --json)
  track_rows.py model TRACK REGION   (occwm eval --model M --ablation --baseline ... --json):
      the model, its ablation and the baselines, then the model minus the best baseline (IoU /
      mIoU, person IoU on the people track) and, autoregressive, the steps at which the model
      is above pose-warp on both scores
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


def model_row(track, region, d):
    rs = d["results"]
    model, base = rs[0], [r for r in rs[1:] if "ablation" not in r["method"]]
    cells = [eval_row(track, region, d)]
    best_iou = max(r["iou"] for r in base)
    best_miou = max(r["miou"] for r in base)
    delta = f"{model['iou'] - best_iou:+.2f} / {model['miou'] - best_miou:+.2f}"
    person = [r["per_class_iou"].get("person") for r in base]
    if model["per_class_iou"].get("person") is not None and any(x is not None for x in person):
        delta += f" (person {model['per_class_iou']['person'] - max(x for x in person if x is not None):+.2f})"
    row = cells[0] + f" {delta} |"
    if "steps" in model:
        warp = next(r for r in base if r["method"] == "pose-warp")
        above = sum(m["iou"] > w["iou"] and m["miou"] > w["miou"]
                    for m, w in zip(model["steps"], warp["steps"]))
        row += f" {above}/{len(model['steps'])} |"
    return row


def main(argv):
    d = json.load(sys.stdin)
    if argv[1] == "stats":
        print(stats_row(argv[2], d))
    elif argv[1] == "model":
        print(model_row(argv[2], argv[3], d))
    else:
        print(eval_row(argv[2], argv[3], d))


if __name__ == "__main__":
    main(sys.argv)
