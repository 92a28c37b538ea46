import json,sys
for f in sys.argv[1:]:
    d=json.load(open(f))
    for s in d['per_seed']:
        print(s['seed'], 'top1 %d/%d'%(s['single_top1']['k'],s['single_top1']['n']), 'pairs %d/%d'%(s['pair_both_found']['k'],s['pair_both_found']['n']), 'nospur %d/%d'%(s['single_no_spurious']['k'],s['single_no_spurious']['n']), round(s['median_test_shrink'],3))
    for r in d['results']:
        if sorted(r['true_effects'])!=sorted(r['found']):
            tp={k:{kk:(round(vv,5) if isinstance(vv,float) else vv) for kk,vv in v.items()} for k,v in r['true_params'].items() if k!='drive_off_nominal'}
            print('   MISS',r['seed'],r['index'],r['true_effects'],'->',r['found'],r['error'][:80], json.dumps(tp)[:260])
