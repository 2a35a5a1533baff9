# ssdfd replicas on Kubernetes (server/deploy/README.md): a Deployment whose
# pods serve one scene package from a read-only volume, probed on the
# health endpoint; a Service in front (TCP); a PodDisruptionBudget so that
# drains and node maintenance keep two replicas serving.
#
# Needs: the package on a ReadOnlyMany volume (claim ssdf-scene), the token
# in Secret ssdf-token (key: token), an image with ssdfd at /usr/local/bin.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: ssdfd
  labels: {app: ssdfd}
spec:
  replicas: 3
  selector:
    matchLabels: {app: ssdfd}
  strategy:
    type: RollingUpdate
    rollingUpdate: {maxUnavailable: 0, maxSurge: 1}
  template:
    metadata:
      labels: {app: ssdfd}
    spec:
      # SIGTERM drains: health 503 at once, accepted requests answered, new
      # ones refused with ShuttingDown (clients reconnect through the
      # Service to another pod), exit within --drain-timeout (30 s).
      terminationGracePeriodSeconds: 45
      securityContext:
        runAsNonRoot: true
        runAsUser: 65534
        fsGroup: 65534
      containers:
        - name: ssdfd
          image: registry.example.com/ssdf/ssdfd:latest
          args:
            - --scene=/scene
            - --listen=0.0.0.0:7450
            - --health=0.0.0.0:7451
            - --token-file=/etc/ssdf/token
            - --drain-timeout=30
          ports:
            - {name: ssdf, containerPort: 7450, protocol: TCP}
            - {name: health, containerPort: 7451, protocol: TCP}
          # The health listener opens once the scene is loaded; /live is 200
          # from then on unless the start-up probe render failed.
          startupProbe:
            httpGet: {path: /live, port: health}
            periodSeconds: 2
            failureThreshold: 150   # up to 5 min to load a large package
          readinessProbe:
            httpGet: {path: /health, port: health}
            periodSeconds: 2
            failureThreshold: 1
          livenessProbe:
            httpGet: {path: /live, port: health}
            periodSeconds: 10
            failureThreshold: 3
          resources:
            requests: {cpu: "2", memory: 4Gi}
            limits: {memory: 8Gi}
          securityContext:
            readOnlyRootFilesystem: true
            allowPrivilegeEscalation: false
            capabilities: {drop: [ALL]}
          volumeMounts:
            - {name: scene, mountPath: /scene, readOnly: true}
            - {name: token, mountPath: /etc/ssdf, readOnly: true}
      volumes:
        - name: scene
          persistentVolumeClaim: {claimName: ssdf-scene, readOnly: true}
        - name: token
          secret: {secretName: ssdf-token, defaultMode: 0440}
---
# TCP in front of the ready pods. kube-proxy spreads connections at random,
# not by least connections; put server/deploy/haproxy in front for
# leastconn (its server lines then name the pods, e.g. via a headless
# Service and server-template).
apiVersion: v1
kind: Service
metadata:
  name: ssdfd
  labels: {app: ssdfd}
spec:
  selector: {app: ssdfd}
  ports:
    - {name: ssdf, port: 7450, targetPort: ssdf, protocol: TCP}
---
apiVersion: policy/v1
kind: PodDisruptionBudget
metadata:
  name: ssdfd
spec:
  minAvailable: 2
  selector:
    matchLabels: {app: ssdfd}
