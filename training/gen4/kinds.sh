# Generation 4's noise kinds beyond generation 3's (NEXT_LEVELS of training/gen3/schedule.sh):
# the noise real depth scans measure like (docs/evaluation.md, "Measuring a scanner's noise"):
# wide correlated fields (5–20 ē, up to 0.9 ē) and the per-vertex + wide mix along the
# viewing axis. Sourced by the scripts that train on them.
SCAN_LEVELS=corr:0.9@10,corr:0.6@20,corr:0.5@5,view:0.6@10,view:0.3@5,view:0.5@10+axis:0.4,view:0.3@8+axis:0.3,axis:0.3,depth:0.6@8
