closed_loop: [['knee_link_a', 'knee_link_b']]
type: ['3d']
name_mot: ['hip', 'crank_joint']
