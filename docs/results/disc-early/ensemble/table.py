import json
ld=lambda R,e: json.load(open(f'{R}/{e}/metrics.json'))
A='/work/fg/run-disc-ens'; P='/work/fg/run-disc-early'
def get(e,grp,m,k):
    for R in (A,P):
        d=ld(R,e); src=d['by_seen_task_camera'][grp] if grp else d['models']
        if m in src: return src[m][k]
rows=[('paired `cf_auroc`, new episodes, `corner`','eval','seen/corner','cf_auroc'),
('paired `cf_auroc_same_label`, same clips','eval','seen/corner','cf_auroc_same_label'),
('paired `cf_auroc_same_label`, unseen camera `corner2`','eval','seen/corner2','cf_auroc_same_label'),
('paired `cf_auroc`, test split (pose-matched)','eval-test',None,'cf_auroc'),
('same, `cf_auroc_same_label`','eval-test',None,'cf_auroc_same_label'),
('paired `cf_auroc`, held-out hand views','eval-hand',None,'cf_auroc'),
('same, `cf_auroc_same_label`','eval-hand',None,'cf_auroc_same_label')]
R2=[('VOC, new episodes, `corner`','eval','seen/corner','voc'),
('`voc_other_goal`, same clips','eval','seen/corner','voc_other_goal'),
('VOC, unseen camera `corner2`','eval','seen/corner2','voc'),
('VOC, egocentric `gripperPOV`','eval','seen/gripperPOV','voc'),
('VOC, unseen tasks, `corner`','eval','unseen/corner','voc'),
('VOC, held-out hand views','eval-hand',None,'voc')]
B=['pixel','random_encoder','imagenet_lite0']
print("| metric | early-fused discriminator, seeds 0 / 1 / 2; mean of 3 | concat, seed 0 (2026-12-21c) | pixel / random / ImageNet |")
print('|---|---|---|---|')
f=lambda e,grp,ms,k: ' / '.join(f"{get(e,grp,m,k):.2f}" for m in ms)
for lab,e,grp,k in rows:
    D=['discriminator-early-s0','discriminator-early-s1','discriminator-early-s2']
    conc=ld(P,e); src=conc['by_seen_task_camera'][grp] if grp else conc['models']
    print(f"| {lab} | {f(e,grp,D,k)}; {get(e,grp,'discriminator-early-ens',k):.2f} | {src['discriminator'][k]:.2f} | {f(e,grp,B,k)} |")
for lab,e,grp,k in R2:
    D=['rank2reward-early-s0','rank2reward-early-s1','rank2reward-early-s2']
    conc=ld(P,e); src=conc['by_seen_task_camera'][grp] if grp else conc['models']
    print(f"| Rank2Reward over it: {lab} | {f(e,grp,D,k)}; {get(e,grp,'rank2reward-early-ens',k):.2f} | {src['rank2reward'][k]:.2f} | {f(e,grp,B,k)} |")
