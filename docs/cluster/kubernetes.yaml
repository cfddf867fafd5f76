# The `paper` profile of `cargo xtask reproduce` as Kubernetes Indexed Jobs
# over a shared volume (ReadWriteMany). `--list-stages` numbers the stages
# wave 0 first (the paper profile: 16 trainings and 32 baseline tests,
# indices 0-47) then wave 1 (32 tests of learned policies, 48-79, each
# needing its training): create the wave-0 Job, then the wave-1 Job once it has
# completed, then the report Job. The image is any image with the release
# `xtask` binary at /usr/local/bin/xtask (built from this repository).
#   cargo xtask reproduce --profile paper --list-stages
apiVersion: batch/v1
kind: Job
metadata:
  name: maasa-paper-wave0
spec:
  completionMode: Indexed
  completions: 48           # wave 0's stages
  parallelism: 48
  backoffLimitPerIndex: 3    # a failed stage is retried and resumes from its checkpoint
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: stage
          image: registry.example/maasa-xtask:latest
          command: ["/bin/sh", "-c"]
          # A finished stage returns at once; a retried one resumes from its checkpoint.
          args:
            - xtask reproduce --profile paper --out /shared/maasa --quiet --stage-index "$JOB_COMPLETION_INDEX"
          resources:
            requests: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: shared, mountPath: /shared }
      volumes:
        - name: shared
          persistentVolumeClaim: { claimName: maasa-shared }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: maasa-paper-wave1
spec:
  completionMode: Indexed
  completions: 32           # wave 1's stages
  parallelism: 32
  backoffLimitPerIndex: 3    # a failed stage is retried and resumes from its checkpoint
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: stage
          image: registry.example/maasa-xtask:latest
          command: ["/bin/sh", "-c"]
          # Refuses to start (and is retried) while its training is not finished.
          args:
            - xtask reproduce --profile paper --out /shared/maasa --quiet --stage-index "$((JOB_COMPLETION_INDEX + 48))"
          resources:
            requests: { cpu: "2", memory: 4Gi }
          volumeMounts:
            - { name: shared, mountPath: /shared }
      volumes:
        - name: shared
          persistentVolumeClaim: { claimName: maasa-shared }
---
apiVersion: batch/v1
kind: Job
metadata:
  name: maasa-paper-report   # create after every stage has completed
spec:
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: collect
          image: registry.example/maasa-xtask:latest
          command: ["xtask", "reproduce", "--profile", "paper", "--out", "/shared/maasa", "--collect", "--quiet"]
          volumeMounts:
            - { name: shared, mountPath: /shared }
      volumes:
        - name: shared
          persistentVolumeClaim: { claimName: maasa-shared }
