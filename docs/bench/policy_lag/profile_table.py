"""The tables of profile.sh: per process (and the busiest threads), seconds on a core, waiting for
a core and asleep over the process's life; the stage's wall and updates/s against bench-learner."""
import collections, json, os, re

out = os.environ['OUT_DIR']


def role(cmd):
    if '--evaluate' in cmd:
        return 'evaluator'
    if cmd.split()[0].endswith('/actor') or ' --actor-id ' in cmd:
        return 'actor'
    if cmd.split()[0].endswith('/learner'):
        return 'learner'
    return 'launcher'


def bound(env):
    text = open(f'{out}/bench_learner_{env}.txt').read()
    return float(re.findall(r'updates_per_s=([0-9.]+)', text)[-1])


for env in ['half_cheetah', 'ant']:
    ups_bound = bound(env)
    print(f'\n### {env} (bench-learner {ups_bound:.1f} updates/s)\n')
    print('| run | process | thread | life s | on a core s | waiting for a core s | asleep s |')
    print('|---|---|---|---|---|---|---|')
    for arm in ['inline', 'lag1']:
        base = f'{out}/{env}-{arm}'
        roles = {}
        for line in open(f'{base}.sched.pids'):
            pid, _, cmd = line.strip().partition(' ')
            roles[pid] = role(cmd)
        first, last = {}, {}
        for line in open(f'{base}.sched'):
            parts = line.split()
            if len(parts) != 6:
                continue  # a thread that ended while it was read
            t, pid, tid, comm, on, rq = parts
            key = (pid, tid, comm)
            v = (float(t), int(on) / 1e9, int(rq) / 1e9)
            first.setdefault(key, v)
            last[key] = v
        per_process = collections.defaultdict(lambda: [0.0, 0.0, 0.0, 0.0])
        threads = []
        for key, (t1, on1, rq1) in last.items():
            t0, on0, rq0 = first[key]
            life, on, rq = t1 - t0, on1 - on0, rq1 - rq0
            r = roles.get(key[0], '?')
            p = per_process[r]
            p[0] = max(p[0], life)
            p[1] += on
            p[2] += rq
            threads.append((on, r, key[2], life, rq))
        # A process's threads summed (asleep is a thread's own); then each thread busy for 0.2 s or more.
        for r, (life, on, rq, _) in sorted(per_process.items()):
            print(f'| {arm} | {r} | all | {life:.1f} | {on:.1f} | {rq:.1f} | — |')
        for on, r, comm, life, rq in sorted(threads, reverse=True):
            if on >= 0.2:
                print(f'| {arm} | {r} | {comm} | {life:.1f} | {on:.1f} | {rq:.1f} | {max(life - on - rq, 0):.1f} |')
    print()
    for arm in ['inline', 'lag1']:
        d = f'{out}/{env}-{arm}'
        ms = [json.loads(l) for l in open(f'{d}/metrics.jsonl')]
        s = json.load(open(f'{d}/summary.json'))
        train = sum(1000 / m['time/sps'] for m in ms[1:]) / len(ms[1:])
        evals = sum(m.get('time/eval_s', 0) for m in ms)
        print(f"{arm}: wall {s['wall_s']:.1f} s, {s['updates']} updates, bound {s['updates'] / ups_bound:.1f} s, "
              f"wall / bound {s['wall_s'] * ups_bound / s['updates']:.2f}, train epoch {train:.2f} s "
              f"(bound {1000 / ups_bound:.2f} s), time/eval_s summed {evals:.1f} s")
    hot = f'{out}/{env}-lag1.hot.txt'
    if os.path.exists(hot):
        print('\nlearner process, hottest functions (perf, epochs ~5-15):\n')
        print(''.join('    ' + ' '.join(l.split()[:3]) + '\n' for l in open(hot)))
