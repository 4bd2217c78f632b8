# Table of refine_table.sh: label:folder pairs, each folder holding <lane>_{fw,causal,smooth}.json
# from `grcpose eval` and <lane>_diag.json from `grcpose track --diagnostics`.
import json, os, sys
print(f"{'lane':13} {'mode':7} {'run':10} {'AR':>5} {'MSSD':>5} {'MSPD':>5} {'VSD':>5} {'ADD-S':>5} "
      f"{'M50':>5} {'ms/fr':>6} {'refine':>6}")
for lane in ['metric_depth', 'gen_depth', 'metric_rgb']:
    for mode in ['fw', 'causal', 'smooth']:
        for arg in sys.argv[1:]:
            label, folder = arg.split(':', 1)
            f = f"{folder}/{lane}_{mode}.json"
            if not os.path.exists(f):
                continue
            s = json.load(open(f))['scores']
            ms = refine_ms = float('nan')
            diag = f"{folder}/{lane}_diag.json"
            if mode != 'fw' and os.path.exists(diag):
                frames = [x for t in json.load(open(diag)) for x in t['frames'] if 'ms' in x]
                ms = sum(x['ms']['total'] for x in frames) / len(frames)
                refine_ms = sum(x['ms'].get('dense_refine', 0) for x in frames) / len(frames)
            print(f"{lane:13} {mode:7} {label:10} {100*s['ar']:5.1f} {100*s['ar_mssd']:5.1f} "
                  f"{100*s['ar_mspd']:5.1f} {100*s['ar_vsd']:5.1f} {s['adds_auc']:5.1f} "
                  f"{100*s['motion']['50px_0.5d']['value']:5.1f} {ms:6.0f} {refine_ms:6.1f}")
