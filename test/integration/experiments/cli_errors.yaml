# heli-experiments refusals, word for word (test_cli.py: test_errors_name_the_argument_and_the_fix).
# {results}: a results directory (smoke), {bags}: its bags/, {bag}: one bag, {plain}: an
# empty directory, {tmp}: a temporary directory. Each error names the argument as given,
# what was expected and, where there is one, what would work.
- argv: [metrics, "{results}"]
  error: "{results}: a results directory, not a bag; give its bags: {bags}/*"
- argv: [metrics, "{bags}"]
  error: "{bags}: a directory of bags, not a bag; give the bags in it: {bags}/*"
- argv: [metrics, "{bag}/smoke__lqr.mcap"]
  error: "{bag}/smoke__lqr.mcap: a file of a bag; give the bag directory that holds it: {bag}"
- argv: [metrics, "{plain}"]
  error: "{plain}: not a bag directory (it has no metadata.yaml); expected a rosbag2 bag
    directory (one holding metadata.yaml)"
- argv: [metrics, "{bag}", --window, "100:200"]
  error: "--window 100:200: no sample of {bag} in it (the bag covers [0, 2] s)"
- argv: [metrics, "{bag}", --json, "{tmp}/no/m.json"]
  error: "--json {tmp}/no/m.json: its directory {tmp}/no does not exist"
- argv: [metrics, "{bag}", --json, "{tmp}"]
  error: "--json {tmp}: a directory; expected a file name, e.g. {tmp}/metrics.json"
- argv: [report, "{bag}"]
  error: "{bag}: a bag directory, not a results directory; make one with `heli-experiments
    metrics {bag} --json OUT/metrics.json`, then `report OUT`"
- argv: [report, "{results}/metrics.json"]
  error: "{results}/metrics.json: a metrics document; `report` takes the directory that
    holds it: {results}"
- argv: [report, "{plain}"]
  error: "{plain}: no metrics.json in it; expected a results directory written by
    `heli-experiments run` or `reproduce` (or `metrics BAG... --json DIR/metrics.json`)"
- argv: [report, "{bags}"]
  error: "{bags}: a directory of bags without metrics.json; make it with `heli-experiments
    metrics {bags}/* --json {bags}/metrics.json`"
- argv: [run, "{results}"]
  error: "{results}: a results directory; to repeat one of its runs give its bag directory,
    e.g. {bags}/<run>"
- argv: [run, "{bag}/metadata.yaml"]
  error: "{bag}/metadata.yaml: a file of a bag; to repeat its run give the bag directory:
    {bag}"
- argv: [run, "{plain}"]
  error: "{plain}: a directory without run.yaml; expected a scenario YAML file, a shipped
    scenario's name or a bag directory written by heli-experiments"
- argv: [run, smoke, --out, "{results}/report.md"]
  error: "--out {results}/report.md: exists and is not a directory"
- argv: [run, smoke, --jobs, "0"]
  error: "argument --jobs: expected a whole number >= 1, got '0' (in 'heli-experiments
    run'; see --help)"
