# Cross-check of torobo-model against Pinocchio (pip install pin), optional, not run by CI:
#   cargo run -q -p torobo-model --example dump_dynamics > /tmp/ours.json
#   python3 crates/torobo-model/tools/pinocchio_check.py /tmp/ours.json
import json, numpy as np, pinocchio as pin, tomllib
import os, sys
root=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "robots", "torobo") + "/"
model=pin.buildModelFromUrdf(root+"torobo.urdf")
arm=tomllib.load(open(root+"torobo.armature.toml","rb"))["armature"]
ours=json.load(open(sys.argv[1]))
names=ours["joints"]
idx=[model.joints[model.getJointId(n)].idx_q for n in names]
for n,a in arm.items(): model.armature[model.joints[model.getJointId(n)].idx_v]=a
data=model.createData()
def to_pin(x):
    y=np.zeros(model.nq)
    for i,j in enumerate(idx): y[j]=x[i]
    return y
def from_pin(y): return np.array([y[j] for j in idx])
worst={}
for c in ours["cases"]:
    q,v,a,t=(to_pin(c[k]) for k in ("q","v","a","tau_in"))
    g=from_pin(pin.computeGeneralizedGravity(model,data,q))
    M=pin.crba(model,data,q); M=np.triu(M)+np.triu(M,1).T
    Mo=np.array([[M[idx[r],idx[s]] for s in range(16)] for r in range(16)])
    tau=from_pin(pin.rnea(model,data,q,v,a))
    qdd=from_pin(pin.aba(model,data,q,v,t))
    for k,ref,me in (("g",g,c["g"]),("M",Mo,c["M"]),("rnea",tau,c["rnea"]),("aba",qdd,c["aba"])):
        e=np.max(np.abs(np.array(me)-ref)); s=np.max(np.abs(ref))
        worst[k]=max(worst.get(k,0),e/s)
print("pinocchio",pin.__version__,"max relative difference (max|ours-pin|/max|pin|):",worst)
q0=np.zeros(model.nq); print("pin g(0) left arm:",from_pin(pin.computeGeneralizedGravity(model,data,q0))[:6])
