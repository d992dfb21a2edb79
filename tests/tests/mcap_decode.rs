//! A run's MCAP log read by generic tools: the PyPI `mcap` reader with `mcap-protobuf-support`'s
//! decoder, knowing nothing but the file (the schema records carry the protobuf descriptors and
//! the metrics' JSON Schema), decodes every transition field by field; counts and values agree
//! with summary.json, metrics.jsonl and the physics (an episode's first observation is its
//! logged reset state).

use std::process::Command;

use integration_tests::{json_file, scratch_dir};
use serde_json::Value;

/// The tiny DIAYN run inline, one env, 2100 transitions: two episodes cut by the 1000-step time
/// limit and the start of a third.
const SETS: [&str; 6] = [
    "seed=4",
    "train.epochs=3",
    "train.steps_per_epoch=700",
    "train.eval_every=3",
    "train.eval_max_steps=10",
    "train.envs_per_actor=1",
];

const DECODE: &str = r#"
import json, struct, sys
from mcap.reader import make_reader
from mcap.decoder import DecoderFactory as Base
from mcap_protobuf.decoder import DecoderFactory

class Json(Base):
    def decoder_for(self, message_encoding, schema):
        return (lambda data: json.loads(data)) if message_encoding == "json" else None

f32 = lambda x: struct.unpack("<f", struct.pack("<f", x))[0]
out = {"per_actor": {}, "errors": [], "metrics": [], "episodes": {}, "schemas": {}}
prev = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory(), Json()])
    for schema, channel, message, m in reader.iter_decoded_messages():
        out["schemas"][channel.topic] = [schema.name, schema.encoding, channel.message_encoding]
        if channel.topic == "metrics":
            out["metrics"].append(m)
            continue
        a = str(m.actor_id)
        out["per_actor"][a] = out["per_actor"].get(a, 0) + 1
        key = (m.actor_id, m.env_index, m.episode_id)
        err = lambda what: out["errors"].append(f"{key} step {m.step}: {what}")
        if (len(m.obs), len(m.next_obs), len(m.action)) != (17, 17, 6):
            err(f"sizes {len(m.obs)}/{len(m.next_obs)}/{len(m.action)}")
        if any(abs(x) > 1 for x in m.action):
            err("action outside [-1, 1]")
        if m.policy_version > m.learner_version:
            err("policy newer than the learner")
        if m.terminated:
            err("half_cheetah never terminates")
        if m.truncated != (m.step == 999):
            err("truncated is not the time limit")
        if m.step == 0:
            if (len(m.reset_qpos), len(m.reset_qvel)) != (9, 9):
                err("no reset state at step 0")
            elif max(abs(q) for q in m.reset_qpos) > 0.1:
                err("reset qpos beyond the reset noise")
            # half_cheetah's observation is qpos[1:] ++ qvel.
            elif list(m.obs) != [f32(v) for v in list(m.reset_qpos[1:]) + list(m.reset_qvel)]:
                err("first observation is not the reset state")
        elif m.reset_qpos or m.reset_qvel:
            err("reset state after step 0")
        if key in prev:
            last = prev[key]
            if m.step != last.step + 1:
                err(f"follows step {last.step}")
            if list(m.obs) != list(last.next_obs):
                err("obs is not the previous next_obs")
        elif m.step != 0:
            err("episode does not start at step 0")
        prev[key] = m
        e = out["episodes"].setdefault(str(key), {"steps": 0, "env_return": 0.0})
        e["steps"] += 1
        e["env_return"] += m.env_reward
print(json.dumps(out))
"#;

#[test]
fn a_generic_protobuf_reader_decodes_every_transition() {
    let root = scratch_dir("mcap-decode");
    let dir = integration_tests::tiny_run(&root, &["--inline"], &SETS);
    let summary = json_file(&dir.join("summary.json"));

    let out = Command::new("python3").args(["-c", DECODE, dir.join("transitions.mcap").to_str().unwrap()]).output();
    let out = out.expect("python3");
    assert!(out.status.success(), "generic decoder: {}", String::from_utf8_lossy(&out.stderr));
    let py: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(py["errors"], serde_json::json!([]), "field checks");
    assert_eq!(py["schemas"]["transitions/actor0"], serde_json::json!(["clad.Transition", "protobuf", "protobuf"]));
    assert_eq!(py["schemas"]["metrics"], serde_json::json!(["clad.Metrics", "jsonschema", "json"]));
    assert_eq!(py["per_actor"], summary["per_actor"]);
    assert_eq!(summary["transitions_inserted"], 2100);

    let episodes = py["episodes"].as_object().unwrap();
    let steps: Vec<&Value> = ["(0, 0, 0)", "(0, 0, 1)", "(0, 0, 2)"].iter().map(|k| &episodes[*k]["steps"]).collect();
    assert_eq!((episodes.len(), steps), (3, vec![&Value::from(1000), &Value::from(1000), &Value::from(100)]));

    // The metrics channel is metrics.jsonl, decoded as JSON; the episode's logged rewards add up to
    // the return the learner reported for it.
    let lines: Vec<Value> = std::fs::read_to_string(dir.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(py["metrics"].as_array().unwrap(), &lines);
    let reported =
        lines.iter().find_map(|l| l[common::metrics::EPISODE_RETURNS].as_array().filter(|a| !a.is_empty()).cloned());
    let reported = reported.expect("an episode ended")[0].as_f64().unwrap();
    let logged = episodes["(0, 0, 0)"]["env_return"].as_f64().unwrap();
    assert!((logged - reported).abs() < 1e-3 * reported.abs().max(1.0), "logged {logged}, reported {reported}");
    assert_eq!(lines.last().unwrap()[common::metrics::EVAL_RETURN], summary["final_eval_return"]);
    std::fs::remove_dir_all(&root).unwrap();
}

/// Transition messages that do not decode (written here with PyPI `mcap`: protobuf-labelled
/// bytes that are not a transition) are counted and reported, not dropped in silence.
#[test]
fn inspect_reports_transition_messages_it_cannot_decode() {
    let root = scratch_dir("mcap-undecodable");
    let file = root.join("bad.mcap");
    let script = r#"
import sys
from mcap.writer import Writer
with open(sys.argv[1], "wb") as f:
    w = Writer(f)
    w.start()
    schema = w.register_schema(name="clad.Transition", encoding="protobuf", data=b"")
    channel = w.register_channel(topic="transitions/actor0", message_encoding="protobuf", schema_id=schema)
    for i in range(3):
        w.add_message(channel_id=channel, log_time=i, publish_time=i, data=b"\xff\xff\xff\xff")
    w.finish()
"#;
    let out = Command::new("python3").args(["-c", script, file.to_str().unwrap()]).output().expect("python3");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = integration_tests::launcher(&["inspect", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("transitions: 0 over 0.0 s\n"), "{text}");
    assert!(text.contains("undecodable: 3 transition messages skipped (a foreign encoding, or malformed)\n"), "{text}");
    let out = integration_tests::launcher(&["inspect", file.to_str().unwrap(), "--json"]);
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["undecodable"], 3);
    std::fs::remove_dir_all(&root).unwrap();
}
