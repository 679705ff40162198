"""Issue 11's byte-identity check. Usage: python3 scripts/compare_run_folders.py OLD_EXPERIMENT_DIR NEW_EXPERIMENT_DIR

Compares the episodes.csv and detections.csv of two experiment folders:
the old format (episode,return,length,stage,env_step,update and
update,episode,env_step,p_value,score,extent) converted to the new one."""
import sys, os, csv, io
old, new = sys.argv[1], sys.argv[2]
NEW_EP = "episode,env_step,update,stage,charts/episodic_return,charts/episodic_length"
NEW_DET = "update,episode,env_step,detect/p_value,detect/score,detect/extent"
def conv_ep(text):
    lines = text.splitlines()
    assert lines[0] == "episode,return,length,stage,env_step,update", lines[0]
    out = [NEW_EP]
    for l in lines[1:]:
        e, r, ln, st, es, u = l.split(",")
        out.append(",".join([e, es, u, st, r, ln]))
    return "\n".join(out) + "\n"
def conv_det(text):
    lines = text.splitlines()
    assert lines[0] == "update,episode,env_step,p_value,score,extent", lines[0]
    return "\n".join([NEW_DET] + lines[1:]) + "\n"
runs = sorted(d for d in os.listdir(old) if os.path.isdir(os.path.join(old, d)))
same = diff = 0
for d in runs:
    for f, conv in [("episodes.csv", conv_ep), ("detections.csv", conv_det)]:
        a = conv(open(os.path.join(old, d, f)).read())
        b = open(os.path.join(new, d, f)).read()
        if a == b:
            same += 1
        else:
            diff += 1
            print("DIFFERENT", d, f)
print(f"{len(runs)} runs, {same} files byte-identical after conversion, {diff} different")
