#!/usr/bin/env python3
"""Compares the output files of two case folders made by two builds (logs aside):
byte-identical, identical but for the case folder path, or the JSON keys that differ (expected: run-time
figures only). Usage: compare_case_outputs.py CASE_A CASE_B  (e.g. before and after a refactoring)."""
import json,os,sys
A,B=sys.argv[1],sys.argv[2]
files=sorted(os.path.relpath(os.path.join(d,f),A) for d,_,fs in os.walk(A) for f in fs)
same=0; path_only=0; timing=[]; other=[]
def walk(a,b,p,out):
    if isinstance(a,dict) and isinstance(b,dict):
        for k in set(a)|set(b): walk(a.get(k),b.get(k),p+'/'+k,out)
    elif isinstance(a,list) and isinstance(b,list) and len(a)==len(b):
        for i,(x,y) in enumerate(zip(a,b)): walk(x,y,p+f'[{i}]',out)
    elif a!=b: out.append(p)
for f in files:
    if f.startswith('logs/'): continue
    pa,pb=os.path.join(A,f),os.path.join(B,f)
    if not os.path.exists(pb): other.append(f+' (missing)'); continue
    x=open(pa,'rb').read(); y=open(pb,'rb').read()
    if x==y: same+=1; continue
    x2=x.replace(A.encode(),B.encode())
    if x2==y: path_only+=1; continue
    if f.endswith('.json'):
        out=[]; walk(json.loads(x2),json.loads(y),'',out)
        timing.append((f,out))
    else: other.append(f)
print(f'{len([f for f in files if not f.startswith("logs/")])} files (logs excluded): {same} byte-identical, {path_only} identical but for the case folder path')
for f,o in timing: print('JSON differs:',f,sorted(set(o))[:12], len(o))
for f in other: print('OTHER:',f)
